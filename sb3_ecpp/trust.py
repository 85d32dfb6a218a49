"""Which model files may be loaded: SB3 zips and replay buffers are pickles, and a pickle can run any code.

SB3 saves a model as a zip whose ``data`` entry holds cloudpickled objects, and a replay buffer as a pickle: loading
either runs whatever code the file carries. So the command line loads such a file only when

- this user's sb3-ecpp wrote it (every model, checkpoint and replay buffer the package writes gets a signature
  beside it, ``<file>.sig``: an HMAC-SHA256 of the file under a key kept in ``~/.config/sb3-ecpp/signing.key``,
  or the file ``$SB3_ECPP_SIGNING_KEY`` names), or
- the user says the file is trusted (``--trust-model``).

Every model zip is also checked before it is unpacked: a cap on its entries' unpacked sizes stops a small zip that
expands to gigabytes.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import zipfile
from pathlib import Path
from typing import Union

from sb3_ecpp.files import atomic_write_text

PathLike = Union[str, Path]

#: Largest unpacked size of a model zip's ``data`` entry (JSON settings; SB3's are a few kB to a few MB).
MAX_DATA_BYTES = 64 * 2**20
#: Largest unpacked size of any other entry (weights, optimiser states).
MAX_ENTRY_BYTES = 4 * 2**30
#: Most entries a model zip may have (SB3 writes about five).
MAX_ENTRIES = 64
SUFFIX = ".sig"


class UntrustedFileError(ValueError):
    """A model or replay buffer that this user's sb3-ecpp did not write, loaded without ``--trust-model``."""


def _key_file() -> Path:
    configured = os.environ.get("SB3_ECPP_SIGNING_KEY")
    return Path(configured) if configured else Path.home() / ".config" / "sb3-ecpp" / "signing.key"


def _key() -> bytes:
    path = _key_file()
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor = os.open(path.with_name(path.name + ".new"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(descriptor, "w") as handle:
            handle.write(secrets.token_hex(32))
        os.replace(path.with_name(path.name + ".new"), path)
    return bytes.fromhex(path.read_text().strip())


def _digest(path: Path) -> str:
    mac = hmac.new(_key(), digestmod=hashlib.sha256)
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(2**20), b""):
            mac.update(block)
    return mac.hexdigest()


def sign(path: PathLike) -> Path:
    """Record that this user's sb3-ecpp wrote ``path``: its signature in ``<path>.sig``."""
    path = Path(path)
    return atomic_write_text(path.with_name(path.name + SUFFIX), _digest(path) + "\n")


def is_signed(path: PathLike) -> bool:
    """Whether ``path`` carries a valid signature of this user's key (and has not changed since)."""
    path = Path(path)
    signature = path.with_name(path.name + SUFFIX)
    try:
        recorded = signature.read_text().strip()
    except (OSError, UnicodeDecodeError):
        return False
    return path.is_file() and hmac.compare_digest(recorded, _digest(path))


def check_trusted(path: PathLike, trusted: bool, what: str = "model") -> None:
    """
    Refuse to unpickle ``path`` unless ``trusted`` or signed by this user's sb3-ecpp.

    :raises UntrustedFileError: with one line that names the file and ``--trust-model``
    """
    if trusted or is_signed(path):
        return
    raise UntrustedFileError(f"{path} is a {what} this sb3-ecpp did not write; SB3 models and replay buffers are "
                             f"pickles, and loading one runs any code it carries: pass --trust-model only for a file "
                             f"you trust")


def check_model_zip(path: PathLike) -> None:
    """
    Refuse a model zip whose entries would unpack to more than the caps, before anything is unpacked.

    :raises ValueError: naming the file and the entry
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            entries = archive.infolist()
    except (zipfile.BadZipFile, OSError) as error:
        raise ValueError(f"{path} is not a model zip ({error})") from None
    if len(entries) > MAX_ENTRIES:
        raise ValueError(f"{path} has {len(entries)} entries; a model zip has at most {MAX_ENTRIES}")
    for entry in entries:
        cap = MAX_DATA_BYTES if entry.filename == "data" else MAX_ENTRY_BYTES
        if entry.file_size > cap:
            raise ValueError(f"{path}: entry {entry.filename!r} unpacks to {entry.file_size / 2**20:.0f} MiB, over "
                             f"the cap of {cap / 2**20:.0f} MiB for it")


def write_signed(path: PathLike, write) -> Path:
    """:func:`~sb3_ecpp.files.atomic_write` ``path`` through ``write(temporary_path)``, then :func:`sign` it."""
    from sb3_ecpp.files import atomic_write

    atomic_write(path, write)
    sign(path)
    return Path(path)
