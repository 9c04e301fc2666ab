"""Is this exception a Ctrl-C, and leaving a process at once (light: usable while the CLI is still
being imported, and in the run workers, which never import the CLI)."""


def caused_by_ctrl_c(e: BaseException | None) -> bool:
    """A KeyboardInterrupt, or an exception caused by one: a Ctrl-C that lands inside a C
    extension's initialisation surfaces as an ImportError ("initialization failed")."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def flush_and_exit(code: int):  # pragma: no cover - ends the process
    """Flush stdout/stderr and leave the process at once with ``code`` (no interpreter teardown)."""
    import os
    import sys

    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # noqa: BLE001 - a closed stream: nothing to flush
            pass
    os._exit(code)
