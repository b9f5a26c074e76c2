"""Where numba keeps the compiled kernels, so a read-only install never crashes.

numba's ``cache=True`` raises "no locator available" when neither the package's ``__pycache__``
nor the user's cache directory (``~/.cache/numba``) is writable: a read-only root filesystem, or
a system-wide install run by an unprivileged user. Before the first kernel is compiled this module
picks, in order: ``NUMBA_CACHE_DIR`` if the user set a writable one, the package's
``__pycache__``, the user's cache, a private directory under the temporary directory (one warning
line), or no cache at all: kernels are compiled in memory on every run (one warning line).
:func:`njit` is numba's, with ``cache=True`` honoured only when a cache directory was found.

numba itself (a third of a second to import) is imported when a kernel first runs, not when a
module defining kernels is imported: ``armcal --help``, ``encoders`` and ``history`` never load
it. A kernel calling another kernel gets the compiled one (numba cannot call a Python object).
"""

from __future__ import annotations

import functools
import logging
import os
import stat
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def _writable(path: Path) -> bool:
    """Whether numba could cache in ``path`` (created if missing), tested as numba tests it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _user_cache_dir() -> Path:
    """numba's user-wide cache directory on this platform (its ``appdirs`` rule)."""
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA", Path.home())) / "numba" / "Cache"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "numba"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"


def _private_temp_dir() -> Path | None:
    """A cache directory under the temporary directory that only this user can write.

    The name is fixed per user so later runs find the cache; a directory of that name owned by
    someone else, or writable by others, is not used (numba's index is a pickle): a fresh one is.
    """
    base = Path(tempfile.gettempdir())
    path = base / f"armcal-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        info = path.lstat()
        safe = stat.S_ISDIR(info.st_mode) and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
        if hasattr(os, "getuid"):
            safe = safe and info.st_uid == os.getuid()
        if not safe:
            path = Path(tempfile.mkdtemp(prefix="armcal-numba-"))
    except OSError:
        return None
    return path if _writable(path) else None


#: numba's first choice: the ``__pycache__`` beside the kernels' sources.
PACKAGE_CACHE = Path(__file__).resolve().parent / "__pycache__"


def _choose_cache(package_cache: Path = PACKAGE_CACHE) -> bool:
    """Point numba at a writable cache directory; False when there is none (compile in memory)."""
    chosen = os.environ.get("NUMBA_CACHE_DIR")
    if chosen and _writable(Path(chosen)):
        return True
    if not chosen and (_writable(package_cache) or _writable(_user_cache_dir())):
        return True
    unwritable = chosen or f"{package_cache} and {_user_cache_dir()}"
    fallback = _private_temp_dir()
    if fallback is None:
        log.warning(
            "numba cache: %s not writable and no temporary directory either; compiling the "
            "kernels in memory (a few seconds more at every start)",
            unwritable,
        )
        return False
    log.warning("numba cache: %s not writable; caching the kernels in %s", unwritable, fallback)
    os.environ["NUMBA_CACHE_DIR"] = str(fallback)
    from numba.core import config as numba_config

    numba_config.reload_config()  # numba read its environment at import
    return True


@functools.cache
def _cache_on_disk() -> bool:
    """Whether compiled kernels are cached on disk in this process (chosen once)."""
    return _choose_cache()


class LazyKernel:
    """A function compiled by ``numba.njit`` when first called (or when a kernel calling it is)."""

    _lock = threading.RLock()

    def __init__(self, func: Callable[..., Any], cache: bool, options: dict[str, Any]) -> None:
        functools.update_wrapper(self, func)
        self._func = func
        self._cache = cache
        self._options = options
        self._dispatcher: Any = None

    def compiled(self) -> Any:
        """The numba dispatcher; kernels this one calls are compiled first and bound by name."""
        with self._lock:
            if self._dispatcher is None:
                import numba

                names = self._func.__globals__
                for name in self._func.__code__.co_names:
                    if isinstance(names.get(name), LazyKernel):
                        names[name] = names[name].compiled()
                cache = self._cache and _cache_on_disk()
                self._dispatcher = numba.njit(cache=cache, **self._options)(self._func)
            return self._dispatcher

    def __call__(self, *args: Any) -> Any:
        dispatcher = self._dispatcher if self._dispatcher is not None else self.compiled()
        return dispatcher(*args)


def njit(*, cache: bool = False, **options: Any) -> Callable[[Callable[..., Any]], LazyKernel]:
    """``numba.njit(**options)`` at the first call; ``cache=True`` caches on disk when a cache
    directory could be found."""

    def wrap(func: Callable[..., Any]) -> LazyKernel:
        return LazyKernel(func, cache, options)

    return wrap
