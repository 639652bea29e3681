"""Engine-ready exports (issue 21): each naming's bones against the tool's published list,
and Blender's import of every root-motion mode.

    .venv/bin/python bench/export_names.py [--quick]

For each ``--names`` naming the human skeleton of a ``track`` BVH/FBX is compared with the
tool's published humanoid bone list (``REFERENCE`` of :file:`tests/test_export_names.py`,
kept apart from :mod:`animacy.io.bone_names`'s tables): bones written, reference bones
present, missing, and the bones written beyond the list. Then a walking clip is written in
every naming as BVH (hips, ``in-place``, ``root-bone``) and FBX (all four modes;
``--quick``: the test's two FBX files), imported into headless Blender
(:file:`tests/blender_export_inspect.py`) and checked as the test checks it
(``import_checks``): every reference bone there, arms in a T, hips and wrist where animacy
put them, a root bone on the ground, the armature object travelling only for ``object``
(— where a check does not apply: no root bone).
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy.capture.rotations_from_joints import human_skeleton  # noqa: E402
from animacy.eval.blender import run_blender_script  # noqa: E402
from animacy.io.bone_names import NAMINGS, ROOT_MOTIONS, ExportOptions  # noqa: E402


MARKS = {True: "✓", False: "✗", None: "—"}  # passed, failed, not applicable


def _test_module():
    spec = importlib.util.spec_from_file_location("test_export_names", ROOT / "tests" / "test_export_names.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> dict:
    """Print both tables; ``{"names": {naming: {...}}, "imports": {file name: {check: ok}}}``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="FBX only for the test's two files")
    args = parser.parse_args(argv)
    tests = _test_module()
    skeleton = human_skeleton(tests.LENGTHS)

    names = {}
    print(f"{'naming':<7} {'written':>7} {'reference':>9} {'present':>7}  missing · written beyond the list")
    for naming in NAMINGS:
        written = ExportOptions(naming).skeleton(skeleton).names
        reference = tests.REFERENCE[naming]
        missing = [b for b in reference if b not in written]
        beyond = [b for b in written if b not in reference]
        names[naming] = {"written": len(written), "reference": len(reference), "missing": missing, "beyond": beyond}
        print(f"{naming:<7} {len(written):>7} {len(reference):>9} {len(reference) - len(missing):>7}  "
              f"{', '.join(missing) or '—'} · {', '.join(beyond) or '—'}")

    human, frame = tests.walking_motion(), 9
    fbx = tests.TEST_FBX if args.quick else [(n, m) for n in NAMINGS for m in (None, *ROOT_MOTIONS)]
    imports = {}
    with tempfile.TemporaryDirectory() as folder:
        files = tests.export_files(Path(folder), human, fbx)
        report = run_blender_script(ROOT / "tests" / "blender_export_inspect.py", frame, *files, timeout=600)
        for path, export in files.items():
            imports[Path(path).name] = tests.import_checks(report[path], export, human, frame)
    checks = list(next(iter(imports.values())))
    print(f"\nBlender import, frames 0 and {frame} of a {human.num_frames}-frame walk")
    print(f"{'file':<22} " + " | ".join(checks))
    for name, result in imports.items():
        print(f"{name:<22} " + " | ".join(f"{MARKS[result[c]]:^{len(c)}}" for c in checks))
    passed = sum(all(ok is not False for ok in r.values()) for r in imports.values())
    print(f"{passed} of {len(imports)} files pass every check")
    return {"names": names, "imports": imports}


if __name__ == "__main__":
    main()
