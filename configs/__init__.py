"""The shipped run configs (``*.yaml``), installed as package data of ``torchfabrics.configs``: read through
``importlib.resources`` by ``torchfabrics.train.config``, so a wheel finds them from any working directory."""
