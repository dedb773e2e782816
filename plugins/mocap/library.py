"""The clips at hand by name: pybullet's DeepMimic captures, a standing clip, and files by path.

``stand`` is not a capture of its own: it is the last frame of ``getup_facedown`` (the actor has
risen and stands upright, knees straight, arms down) held for :data:`STAND_SECONDS` at 30 frames
per second. Standing still is an action (paper 001's ``stand``) but none of the shipped clips is
one, and a held frame is what "standing still" means to a motion-energy feature: nothing moves.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from plugins.mocap.amc import load_asf_amc
from plugins.mocap.bvh import load_bvh
from plugins.mocap.deepmimic import load_deepmimic, motions_dir
from plugins.mocap.motion import Motion

ACTIONS: dict[str, str] = {
    "walk": "walk",
    "run": "run",
    "jump": "jump",
    "punch": "punch",
    "kick": "kick",
    "spin": "spin",
    "spinkick": "spinkick",
    "dance_a": "dance",
    "dance_b": "dance",
    "backflip": "backflip",
    "cartwheel": "cartwheel",
    "crawl": "crawl",
    "roll": "roll",
    "getup_facedown": "getup",
    "getup_faceup": "getup",
}
"""Action label of each shipped DeepMimic clip, by clip name."""

STAND_SECONDS = 2.0
STAND_FPS = 30.0


def clip_names() -> list[str]:
    """Names of the clips :func:`load_clip` knows: the shipped DeepMimic clips and ``stand``."""
    shipped = sorted(
        path.stem.removeprefix("humanoid3d_") for path in motions_dir().glob("humanoid3d_*.txt")
    )
    return sorted([name for name in shipped if name in ACTIONS] + ["stand"])


def load_clip(name_or_path: str | os.PathLike[str], *, action: str | None = None) -> Motion:
    """A clip by name (see :func:`clip_names`) or a motion file by path.

    Parameters
    ----------
    name_or_path : str or path-like
        A clip name, or a path to a DeepMimic ``.txt``/``.json``, a ``.bvh``, or an ``.amc``
        (its skeleton is the ``.asf`` of the same stem, or the only ``.asf`` beside it).
    action : str, optional
        The action label; by default the clip's own, or for a file the one its name starts with
        (``walk_01.bvh`` → ``walk``), else ``unknown``.

    Raises
    ------
    FileNotFoundError
        For a name that is neither a known clip nor an existing file.
    ValueError
        For a file whose contents cannot be read as its format.
    """
    name = str(name_or_path)
    if name == "stand":
        source = load_clip("getup_facedown")
        return source.held(
            len(source) - 1,
            int(round(STAND_SECONDS * STAND_FPS)),
            frame_time=1.0 / STAND_FPS,
            name="stand",
            action=action or "stand",
        )
    if name in ACTIONS:
        path = motions_dir() / f"humanoid3d_{name}.txt"
        return load_deepmimic(path, action=action or ACTIONS[name], name=name)
    path = Path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no clip or motion file '{name}' (clips: {', '.join(clip_names())})"
        )
    label = action or _action_from_filename(path.stem)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return load_bvh(path, action=label)
    if suffix == ".amc":
        return load_asf_amc(_asf_for(path), path, action=label)
    if suffix in (".txt", ".json"):
        try:
            return load_deepmimic(path, action=label)
        except (json.JSONDecodeError, KeyError, IndexError) as error:
            raise ValueError(f"'{path}' is not a DeepMimic motion file: {error}") from error
    raise ValueError(f"'{path}': unknown motion format '{suffix}' (expected .txt, .json, .bvh, .amc)")


def _action_from_filename(stem: str) -> str:
    stem = stem.lower().removeprefix("humanoid3d_")
    for clip, label in sorted(ACTIONS.items(), key=lambda item: -len(item[0])):
        if stem.startswith(clip):
            return label
    return "stand" if stem.startswith("stand") else "unknown"


def _asf_for(amc: Path) -> Path:
    same = amc.with_suffix(".asf")
    if same.is_file():
        return same
    # CMU names motions SUBJECT_TRIAL.amc beside SUBJECT.asf.
    subject = amc.parent / (amc.stem.split("_")[0] + ".asf")
    if subject.is_file():
        return subject
    beside = sorted(amc.parent.glob("*.asf"))
    if len(beside) == 1:
        return beside[0]
    raise FileNotFoundError(f"no .asf skeleton for '{amc}' (looked for '{same.name}')")
