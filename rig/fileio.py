"""Files on disk for every part of the project: atomic writes, hashing, and reading an input safely.

- Writes go to a temporary name in the target's folder, are flushed to the disk and renamed
  into place (:func:`write_bytes`, :func:`write_json`, :func:`write_text`): a reader never sees
  half a file, and a process killed mid-write leaves the old file whole. A write replaces only
  a regular file: a device node, a FIFO, a socket or a folder where the file
  should go is refused (``--out /dev/full`` run as root must not rename a file over the device);
  a symbolic link is followed, and the file it points to replaced.
- Inputs are checked before they are opened (:func:`check_input`, :func:`read_bytes`): a FIFO,
  a device or a socket is refused at once (opening a FIFO blocks until someone writes to it),
  and so is a file larger than :func:`max_input_bytes` (the readers hold a file's bytes and its
  parsed columns in memory, about three times its size): the limit is
  :data:`DEFAULT_MAX_INPUT_MIB` MiB, and the environment variable :data:`MAX_INPUT_ENV`
  (``ISU_MAX_INPUT_MB=4096``) lifts it.

Errors are :class:`isu_bench.rig.errors.RunFileError`: one line naming the path.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import stat
import tempfile
from pathlib import Path

from isu_bench.rig.errors import RunFileError

MAX_INPUT_ENV = "ISU_MAX_INPUT_MB"
DEFAULT_MAX_INPUT_MIB = 1024

_UMASK = os.umask(0)
os.umask(_UMASK)
_FILE_MODE = 0o666 & ~_UMASK
_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def one_line(exc: BaseException) -> str:
    """An exception's text on one line, at most 300 characters."""
    return " ".join(str(exc).split())[:300]


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def cannot_write(path: Path, exc: OSError) -> RunFileError:
    """The one-line error for an OSError met while writing ``path``."""
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        return RunFileError(f"{path}: cannot write there: a file stands where a folder is needed ({exc.strerror})")
    if isinstance(exc, IsADirectoryError):
        return RunFileError(f"{path}: cannot write there: it is a folder (give a file name)")
    return RunFileError(f"{path}: cannot write ({exc.strerror or exc})")


def make_folder(directory: Path) -> Path:
    """Create an output folder, with a one-line error when it cannot be."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cannot_write(directory, exc) from None
    return directory


def check_target(path: Path) -> Path:
    """The file a write of ``path`` replaces: ``path``, or the file a symbolic link there points to.

    Refused, in one line, when something other than a regular file stands there (a device, a
    FIFO, a socket, a folder): a rename over it would destroy it or write nowhere.
    """
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise cannot_write(path, exc) from None
    if stat.S_ISLNK(mode):  # write where the link points, and keep the link
        target = Path(os.path.realpath(path))
        return path if target == path else check_target(target)
    if not stat.S_ISREG(mode):
        what = _kind(mode)
        hint = "give a file name" if stat.S_ISDIR(mode) else "give the name of a regular file to write"
        raise RunFileError(f"{path}: cannot write there: it is {what}, and a write replaces only a regular file; {hint}")
    return path


def write_bytes(path: Path, data: bytes) -> None:
    """Write bytes atomically: a temporary file in the same folder, flushed to the disk, then renamed over ``path``."""
    path = check_target(path)
    try:
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        except FileNotFoundError:  # the folder is not there yet
            make_folder(path.parent)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    try:
        os.fchmod(fd, _FILE_MODE)  # mkstemp makes 0600; a user's files follow their umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        check_target(path)  # something may have been put there while we wrote
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise cannot_write(path, exc) from None
        raise


def json_bytes(obj) -> bytes:
    """The bytes :func:`write_json` writes: indented JSON (no NaN), one newline at the end.

    Objects and lists of objects are indented by two spaces a level; a list of plain values
    (numbers, strings, booleans, nulls: a curve, a residual sample) is written on one line, by
    the json module's C encoder, which ``indent`` would turn off for the whole document (a fit's
    2 MB fit.json took three times as long to write as to compute its statistics).
    """
    return ("".join(_indented(obj, "")) + "\n").encode()


_PLAIN = (str, int, float, bool, type(None))
_compact = json.JSONEncoder(allow_nan=False, separators=(", ", ": ")).encode


def _indented(obj, pad: str):
    if isinstance(obj, dict):
        if not obj:
            yield "{}"
            return
        inner = pad + "  "
        yield "{"
        for k, (key, value) in enumerate(obj.items()):
            if not isinstance(key, str):
                key = json.loads(json.dumps({key: 0}))  # the json module's key conversion (numbers, booleans, None)
                key = next(iter(key))
            yield ("\n" if k == 0 else ",\n") + inner + _compact(key) + ": "
            yield from _indented(value, inner)
        yield "\n" + pad + "}"
    elif isinstance(obj, (list, tuple)) and obj and not all(isinstance(v, _PLAIN) for v in obj):
        inner = pad + "  "
        yield "["
        for k, value in enumerate(obj):
            yield ("\n" if k == 0 else ",\n") + inner
            yield from _indented(value, inner)
        yield "\n" + pad + "]"
    else:
        yield _compact(obj)


def write_json(path: Path, obj) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    write_bytes(path, json_bytes(obj))


def write_text(path: Path, text: str) -> None:
    """Write text atomically (temporary file, then rename)."""
    write_bytes(path, text.encode("utf-8"))


def sha256_of(path: Path) -> str:
    """A file's SHA-256, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def now_iso() -> str:
    """The time now in UTC, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# --- inputs ----------------------------------------------------------------------------------
def max_input_bytes() -> int:
    """The largest input file read [bytes]: :data:`DEFAULT_MAX_INPUT_MIB` MiB, or ``ISU_MAX_INPUT_MB`` MiB when set."""
    text = os.environ.get(MAX_INPUT_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_INPUT_MIB << 20
    try:
        mib = float(text)
    except ValueError:
        mib = float("nan")
    if not mib > 0 or mib == float("inf"):
        raise RunFileError(f"{MAX_INPUT_ENV}={text!r}: expected a positive number of MiB (the largest input file read)")
    return int(mib * (1 << 20))


def check_input(path: Path, *, what: str = "file") -> int:
    """Check that ``path`` is a regular file no larger than :func:`max_input_bytes`, before it is opened; its size.

    Raises
    ------
    RunFileError
        No such file; a folder, FIFO, device or socket; a file over the limit (the message
        gives the size, the limit and how to lift it).
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise RunFileError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise RunFileError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise RunFileError(f"{path}: is {_kind(st.st_mode)}, not a regular file; give a {what} on disk (a pipe or a "
                           "device cannot be read twice, and reading one may never end)")
    limit = max_input_bytes()
    if st.st_size > limit:
        need = -(-st.st_size // (1 << 20))
        raise RunFileError(
            f"{path}: {_size(st.st_size)} is larger than the {limit / 2**20:.4g} MiB an input may be (a file is "
            f"read whole into memory, about 3x its size): split it, or lift the limit with the environment variable "
            f"{MAX_INPUT_ENV}={need} (MiB)"
        )
    return st.st_size


def _size(n: int) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 1 << 30 else f"{n / 2**20:.3g} MiB"


def read_bytes(path: Path, *, what: str = "run's data file") -> bytes:
    """An input file's bytes, checked first (:func:`check_input`), with one-line errors."""
    path = Path(path)
    check_input(path, what=what)
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RunFileError(f"{path}: is a folder, not a {what}") from None
    except MemoryError:
        raise RunFileError(f"{path}: not enough memory to read the file ({_size(os.path.getsize(path))})") from None
    except OSError as exc:
        raise RunFileError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None


def read_text(path: Path, *, what: str = "file") -> str:
    """A UTF-8 text input's content, checked first (:func:`check_input`)."""
    data = read_bytes(path, what=what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RunFileError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None


def available_memory() -> int | None:
    """Bytes this process may still allocate: the system's available memory, less under an address-space limit."""
    available = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    available = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm", encoding="ascii") as fh:
                used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            left = max(0, soft - used)
            available = left if available is None else min(available, left)
    except (ImportError, OSError, ValueError):
        pass
    return available


def check_memory(path: Path, need: int, shape: str) -> None:
    """Refuse, before reading, an input whose shape needs more memory (``need`` bytes) than this process has."""
    available = available_memory()
    if available is not None and need > available:
        raise RunFileError(
            f"{path}: {shape} need about {_size(need)} of memory to read, and {_size(available)} are available: split "
            "the file (by time), or read it on a machine with more memory"
        )
