"""Reward machines (RMs): the machine, its tensor form, files, and RM operations.

* :class:`RewardMachine`, :class:`Edge`, :class:`RMError` (:mod:`deeprm.rm.machine`): the
  paper's M = <U, P, u0, uA, delta_u, delta_r> with formula-labelled edges, set or sequential
  (the original's) semantics.
* :class:`TensorRM` (:mod:`deeprm.rm.tensor`): batched delta_u / delta_r on label bitmasks.
* Files (:mod:`deeprm.rm.io`): JSON, a readable text format, the original project's format, and
  DOT export; :func:`load` tells the format from the content.
* :func:`equivalent`, :func:`project`, :func:`compose`: language equivalence with a shortest
  distinguishing trace, projection onto an agent's propositions, parallel composition.
* Ground truth (:mod:`deeprm.rm.library`): the RMs of ThreeButtons and Rendezvous.

``python -m deeprm.rm --help`` shows the command line (show, project, equiv).
"""

import importlib

from deeprm.rm.composition import compose
from deeprm.rm.dot import to_dot
from deeprm.rm.equivalence import equivalent
from deeprm.rm.errors import RMError, RMWarning
from deeprm.rm.events import event_edges, from_event_transitions, is_event_rm
from deeprm.rm.io import detect_format, dumps, load, loads, save
from deeprm.rm.io_json import from_json, to_json
from deeprm.rm.io_original import from_original, to_original
from deeprm.rm.io_text import from_text, to_text
from deeprm.rm.machine import Edge, Label, RewardMachine
from deeprm.rm.projection import project

# Imported on first use: the tensor form needs torch (slow to import, not needed by the file
# tools), and the library must not be imported with the package for
# ``python -m deeprm.rm.library`` to run cleanly.
_LAZY = {
    "TensorRM": "tensor",
    "bits_to_label": "tensor",
    "label_to_bits": "tensor",
    "labels_to_tensor": "tensor",
    "rendezvous_global": "library",
    "rendezvous_local": "library",
    "task_rms": "library",
    "three_buttons_global": "library",
    "three_buttons_local": "library",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        module = importlib.import_module(f"deeprm.rm.{_LAZY[name]}")
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Edge",
    "Label",
    "RMError",
    "RMWarning",
    "RewardMachine",
    "TensorRM",
    "bits_to_label",
    "compose",
    "detect_format",
    "dumps",
    "equivalent",
    "event_edges",
    "from_event_transitions",
    "from_json",
    "from_original",
    "from_text",
    "is_event_rm",
    "label_to_bits",
    "labels_to_tensor",
    "load",
    "loads",
    "project",
    "rendezvous_global",
    "rendezvous_local",
    "save",
    "task_rms",
    "three_buttons_global",
    "three_buttons_local",
    "to_dot",
    "to_json",
    "to_original",
    "to_text",
]
