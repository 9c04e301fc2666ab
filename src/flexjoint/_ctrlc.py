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


def release_semaphores() -> None:
    """Unlink this process's multiprocessing semaphores (process pools, queues) and tell the
    resource tracker: what their finalizers do at a normal exit. Without it a process that leaves
    at once (:func:`flush_and_exit`) makes the tracker print "There appear to be N leaked
    semaphore objects to clean up at shutdown" after the command's own last line."""
    import sys

    util = sys.modules.get("multiprocessing.util")
    syn = sys.modules.get("multiprocessing.synchronize")
    if util is None or syn is None:
        return
    cleanup = getattr(syn.SemLock, "_cleanup", None)
    for fin in list(getattr(util, "_finalizer_registry", {}).values()):
        if cleanup is not None and getattr(fin, "_callback", None) is cleanup:
            try:
                fin()
            except Exception:  # noqa: BLE001 - already unlinked: nothing to release
                pass


def flush_and_exit(code: int):  # pragma: no cover - ends the process
    """Flush stdout/stderr and leave the process at once with ``code`` (no interpreter teardown;
    the multiprocessing semaphores are released first, :func:`release_semaphores`)."""
    import os
    import sys

    release_semaphores()
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # noqa: BLE001 - a closed stream: nothing to flush
            pass
    os._exit(code)
