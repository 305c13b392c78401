"""deeprm: decentralised deep QRM with learnt reward machines (TorchRL + clingo)."""

__version__ = "0.1.0"
