"""Read stretchcap sessions and models from Python: ``open_session``, ``sessions``,
``load_model``. Read-only; pyarrow is the one requirement (DuckDB, pandas, polars and
PyTorch are optional)."""

from .catalog import session_rows, sessions
from .session import Session, SessionError, open_session

__all__ = ["Session", "SessionError", "open_session", "session_rows", "sessions"]
