"""Is this exception a Ctrl-C? (light: usable while the CLI is still being imported)"""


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
