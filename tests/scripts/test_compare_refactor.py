"""scripts/compare_refactor.py's masks: they hide only the fields that change from
run to run (timestamps, random ids, the order of STEP colour blocks), never a
change of geometry, colour or content."""

from __future__ import annotations

import io
import json
import zipfile

from compare_refactor import mask_bytes  # scripts/ is on pytest's pythonpath

GREY = "COLOUR_RGB('',0.95,0.95,0.92)"
BLACK = "DRAUGHTING_PRE_DEFINED_COLOUR('black')"


def _colour_block(first: int, body: int, colour: str) -> str:
    a, b, c = first, first + 1, first + 2
    return (
        f"#{a} = MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION('',(\n"
        f"    #{b}),#9);\n"
        f"#{b} = STYLED_ITEM('color',(#{c}),#{body});\n"
        f"#{c} = {colour};\n"
    )


def _step(stamp: str, blocks: list[tuple[int, str]], x: str = "0.") -> bytes:
    head = (
        "ISO-10303-21;\nHEADER;\n"
        f"FILE_NAME('pattern_plate','{stamp}',('Author'),(\n"
        "    'Open CASCADE'),'Open CASCADE STEP processor 8.0','build123d',\n"
        "  'Unknown');\nENDSEC;\nDATA;\n"
        f"#1 = CARTESIAN_POINT('',({x},0.,0.));\n"
    )
    body = "".join(
        _colour_block(100 + 3 * i, target, colour)
        for i, (target, colour) in enumerate(blocks)
    )
    return (head + body + "ENDSEC;\nEND-ISO-10303-21;\n").encode()


def test_step_time_and_colour_block_order_are_masked():
    a = _step("2026-12-21T09:08:10", [(37, GREY), (67, BLACK)])
    b = _step("2026-12-21T10:11:12", [(67, BLACK), (37, GREY)])
    assert a != b
    assert mask_bytes("plate.step", a) == mask_bytes("plate.step", b)


def test_step_geometry_and_colours_still_count():
    a = _step("2026-12-21T09:08:10", [(37, GREY), (67, BLACK)])
    moved = _step("2026-12-21T09:08:10", [(37, GREY), (67, BLACK)], x="1.")
    swapped = _step("2026-12-21T09:08:10", [(37, BLACK), (67, GREY)])
    retargeted = _step("2026-12-21T09:08:10", [(38, GREY), (67, BLACK)])
    for other in (moved, swapped, retargeted):
        assert mask_bytes("plate.step", a) != mask_bytes("plate.step", other)


def test_pdf_dates_are_masked_not_the_content():
    a = b"<< /CreationDate (D:20261221090922Z) /Title (x) >>\n1 0 0 1 10 20 cm"
    b = a.replace(b"090922", b"101010")
    c = a.replace(b"10 20 cm", b"10 21 cm")
    assert mask_bytes("p.pdf", a) == mask_bytes("p.pdf", b)
    assert mask_bytes("p.pdf", a) != mask_bytes("p.pdf", c)


def test_dxf_times_and_guids_are_masked_not_the_entities():
    a = (
        b"  9\n$TDCREATE\n 40\n2461396.3816203703\n  9\n$FINGERPRINTGUID\n  2\n"
        b"{AABB4260-D3A8-4C54-93F2-18D7F00E8D16}\n  1\n1.4.5 @ "
        b"2026-12-21T09:09:29.926914+00:00\n  0\nLINE\n 10\n302.15\n"
    )
    b = (
        a.replace(b"3816203703", b"3835300924")
        .replace(b"AABB4260", b"F1B1D68D")
        .replace(b"09:09:29.926914", b"09:12:15.149693")
    )
    c = a.replace(b"302.15", b"302.16")
    assert mask_bytes("s.dxf", a) == mask_bytes("s.dxf", b)
    assert mask_bytes("s.dxf", a) != mask_bytes("s.dxf", c)


def _3mf(uuid: str, vertex: str) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr(
            "3D/3dmodel.model",
            f'<object id="1" name="plate" p:UUID="{uuid}"><vertex x="{vertex}"/>',
        )
    return buf.getvalue()


def test_3mf_uuids_are_masked_not_the_mesh():
    a = _3mf("730e2ae1-8e72-43cc-c9c0-905542816666", "1.5")
    b = _3mf("b288d580-6240-4944-90e5-0944b0c20c43", "1.5")
    c = _3mf("730e2ae1-8e72-43cc-c9c0-905542816666", "1.6")
    assert mask_bytes("plate.3mf", a) == mask_bytes("plate.3mf", b)
    assert mask_bytes("plate.3mf", a) != mask_bytes("plate.3mf", c)


def test_manifest_timings_are_dropped_not_the_dimensions():
    doc = {"sheets": 2, "seconds": {"step": 1.2}}
    a = json.dumps(doc).encode()
    b = json.dumps({**doc, "seconds": {"step": 9.9}}).encode()
    c = json.dumps({**doc, "sheets": 3}).encode()
    name = "fabrication.json"
    assert mask_bytes(name, a) == mask_bytes(name, b)
    assert mask_bytes(name, a) != mask_bytes(name, c)


def test_other_formats_are_compared_as_written():
    a = b'<svg width="320mm"><polygon points="160.1467,196.4963"/></svg>'
    assert mask_bytes("pattern.svg", a) == a


def _dxf(classes: list[str], x: str = "302.15") -> bytes:
    records = "".join(
        f"  0\nCLASS\n  1\n{name}\n  2\nAcDb{name.title()}\n 90\n0\n"
        for name in classes
    )
    return (
        f"  0\nSECTION\n  2\nCLASSES\n{records}  0\nENDSEC\n"
        f"  0\nSECTION\n  2\nENTITIES\n  0\nLINE\n 10\n{x}\n  0\nENDSEC\n"
    ).encode()


def test_dxf_class_order_is_masked_not_the_classes():
    a = _dxf(["ACDBPLACEHOLDER", "LAYOUT"])
    b = _dxf(["LAYOUT", "ACDBPLACEHOLDER"])
    assert a != b
    assert mask_bytes("s.dxf", a) == mask_bytes("s.dxf", b)
    assert mask_bytes("s.dxf", a) != mask_bytes("s.dxf", _dxf(["LAYOUT", "MESH"]))
    assert mask_bytes("s.dxf", a) != mask_bytes("s.dxf", _dxf(["LAYOUT"]))
    moved = _dxf(["LAYOUT", "ACDBPLACEHOLDER"], x="302.16")
    assert mask_bytes("s.dxf", a) != mask_bytes("s.dxf", moved)
