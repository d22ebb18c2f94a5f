"""Read stretchcap sessions and models from Python: ``open_session``, ``sessions``,
``load_model``. Read-only; pyarrow is the one requirement (DuckDB, pandas, polars and
PyTorch are optional)."""

from .catalog import session_rows, sessions
from .session import Session, SessionError, open_session


def load_model(path):
    """Reads a model directory: see ``stretchcap.model.Model`` (needs numpy and
    safetensors; PyTorch only for ``.module``)."""
    from .model import load_model as load

    return load(path)


__all__ = ["Session", "SessionError", "load_model", "open_session", "session_rows", "sessions"]
