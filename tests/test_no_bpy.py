"""calib/, cad/ and study/ must import and work without Blender (bpy made
unimportable), and none of them may import addon/."""

import subprocess
import sys
import textwrap


def test_calib_cad_and_study_import_without_bpy():
    code = textwrap.dedent(
        """
        import importlib, pkgutil, sys
        sys.modules["bpy"] = None        # `import bpy` now raises ImportError
        sys.modules["mathutils"] = None
        import focalgrid.calib, focalgrid.cad, focalgrid.study
        names = []
        for pkg in (focalgrid.calib, focalgrid.cad, focalgrid.study):
            for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
                importlib.import_module(m.name)
                names.append(m.name)
        from focalgrid.calib.design import DesignParams, design_pattern, default_camera
        design_pattern(DesignParams(camera=default_camera()[0]))
        assert not any(k.startswith("focalgrid.addon") for k in sys.modules), "addon"
        print(len(names))
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.strip()) >= 5
