"""Where a command may write: the checks on ``--out``, made before anything is read or written.

An output may never be one of the command's inputs: ``isu identify fit bench.csv --out bench.csv``
would replace the raw dyno file with fit.json. So, for every command's ``--out``:

- it is not empty (``--out ''`` would mean the current folder, or fail oddly);
- what stands there already is of the right kind: a regular file (or nothing) where a file is
  written, a folder (or nothing) where a folder is; never a device (``/dev/full``), a FIFO or a
  socket, whose "replacement" by a rename would destroy a special file or write nowhere;
- no file the command writes is a file it reads: the same file by its inode (``os.path.samefile``:
  hard links and symbolic links included), or, for a folder output, an input that lies inside
  the folder at a name the command writes there (an output folder that holds the inputs is
  fine as long as nothing in it is replaced).

An input here is every file the command reads: the run data files a path expands to, their
sidecars, a folder's campaign.json, fit.json, a unit file. Each refusal is one
:class:`~isu_bench.rig.errors.IsuError` line naming the flag, the path and what would be valid.
"""

from __future__ import annotations

import argparse
import os
import stat
from pathlib import Path

from isu_bench.rig.errors import IsuError, OutputError



def out_path(text: str) -> Path:
    """argparse type of ``--out``: a path, never the empty string."""
    if text == "":
        raise argparse.ArgumentTypeError("'' is empty: give a file or folder name ('.' for the current folder)")
    return Path(text)


def _kind(mode: int) -> str:
    for test, word in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return word
    return "a special file"


def _stat(path: Path, flag: str):
    try:
        return path.stat()  # follows a symbolic link: what a write would land on
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        parent = next((p for p in path.parents if p.exists() and not p.is_dir()), path.parent)
        raise OutputError(f"{flag} {path}: cannot write there: a file stands where a folder is needed "
                          f"({parent})") from None
    except OSError as exc:
        raise OutputError(f"{flag} {path}: cannot be checked ({exc.strerror or exc})") from None


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet): it is not the other
        return False


def run_inputs(paths) -> list[Path]:
    """Every file reading ``paths`` (run files, folders, campaign.json) touches: the data files, their
    sidecars, and the campaign.json of a folder that has one."""
    from isu_bench.rig.campaign import run_paths

    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir() and (p / "campaign.json").is_file():
            files.append(p / "campaign.json")
        elif p.name == "campaign.json":
            files.append(p)
    for data in run_paths(paths):
        files += [data, data.with_suffix(".json")]
    return [f for f in dict.fromkeys(files) if f.exists()]


def unit_input(unit) -> list[Path]:
    """The unit file a ``--unit`` (or ``--base``) names, when it names one that exists."""
    if unit is None or str(unit).lower() == "none":
        return []
    from isu_bench.rig.unit import unit_file

    try:
        path = unit_file(unit)
    except IsuError:
        return []  # an unknown name: the command refuses it itself, naming the shipped ones
    return [path] if path.exists() else []


def _alias(out: Path, source: Path) -> str:
    return "" if os.path.abspath(out) == os.path.abspath(source) else f" (the same file as {source})"


def check_out_file(out: Path, inputs=(), *, flag: str = "--out") -> Path:
    """``out`` may be written as a file: nothing or a regular file stands there, and it is no input."""
    out = Path(out)
    for source in inputs:
        if _same(out, source):
            raise OutputError(f"{flag} {out}: is an input of this command{_alias(out, source)}; writing there would "
                              "replace it: give another file name")
    st = _stat(out, flag)
    if st is None:
        return out
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{flag} {out}: is a folder; give a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{flag} {out}: is {_kind(st.st_mode)}, not a regular file; give a file name")
    return out


def check_out_folder(out: Path, inputs=(), *, writes=None, flag: str = "--out") -> Path:
    """``out`` may be written as a folder: nothing or a folder stands there, it is no input, and no input
    lies in it at a place the command writes (``writes(relative_path) -> bool``; None: nowhere)."""
    out = Path(out)
    for source in inputs:
        if _same(out, source):
            raise OutputError(f"{flag} {out}: is an input of this command{_alias(out, source)}; give another folder")
    st = _stat(out, flag)
    if st is None:
        return out
    if not stat.S_ISDIR(st.st_mode):
        if stat.S_ISREG(st.st_mode):
            raise OutputError(f"{flag} {out}: cannot write there: a file stands where a folder is needed (give a "
                              "folder; it is created when missing)")
        raise OutputError(f"{flag} {out}: is {_kind(st.st_mode)}, not a folder; give a folder (it is created when "
                          "missing)")
    if writes is not None:
        root = out.resolve()
        for source in inputs:
            relative = _inside(root, source)
            if relative is not None and writes(relative):
                raise OutputError(f"{flag} {out}: this command writes {relative} there, which is an input ({source}); "
                                  "give another folder")
    return out


def _inside(root: Path, source: Path) -> Path | None:
    """``source`` relative to the folder ``root``, when it lies inside it (as named, or where a link leads)."""
    for where in (source.parent.resolve() / source.name, source.resolve()):
        try:
            return where.relative_to(root)
        except ValueError:
            pass
    return None


def check_writes(paths, inputs, *, flag: str = "--out") -> None:
    """None of the files about to be written (``paths``) is an input: for outputs whose names are known
    only once the command has made them (the tables a fit.json gives)."""
    for path in paths:
        for source in inputs:
            if _same(path, source):
                raise OutputError(f"{flag}: writing {path} would replace an input of this command ({source}); "
                                  "give another folder")


def in_campaign(relative: Path) -> bool:
    """Whether a campaign folder's writer may write at ``relative`` (isu rig simulate, isu rig session): the
    campaign's own list of what it writes (:func:`isu_bench.rig.campaign.written_here`), read from the run
    file formats and the CAN log formats; a file of another kind in the folder is never written."""
    from isu_bench.rig.campaign import written_here  # the campaign's writer, loaded by the commands that use it

    return written_here(relative)
