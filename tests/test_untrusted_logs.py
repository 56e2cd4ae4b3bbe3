"""A log from someone else, edited or foreign: info, validate, view and replay end with exit 0,
1 or 2, never a traceback, and write nothing outside the test's folders. Edits keep valid CRCs
(rewritten by the `mcap` package's reader and our writer), so each reaches the field it edits;
the fuzz test flips bytes and truncates, which the CRCs and the record limits catch."""
import random
import struct
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import recorded_log
from mocosim.pipeline.cli import main
from test_security import rewrite_log

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
COMMANDS = ("info", "validate", "view", "replay")


@pytest.fixture(scope="module")
def good_log(tmp_path_factory, cache):
    return recorded_log(tmp_path_factory, cache, "planar2_adaptive_slotine_li.yaml", ["duration=0.05"])


def _outcomes(log: Path, tmp: Path, cache) -> dict:
    """Each command on `log`, run from an empty working folder that must stay empty (outputs
    go only where -o and --save say)."""
    import os

    out = {}
    runner = CliRunner()
    before = set(tmp.iterdir())
    cwd = tmp / "cwd"
    cwd.mkdir(exist_ok=True)
    home = os.getcwd()
    os.chdir(cwd)
    try:
        for cmd in COMMANDS:
            args = [cmd, str(log)] + ({"view": ["--save", str(tmp / "x.rrd")],
                                       "replay": ["-o", str(tmp / "r")]}.get(cmd, []))
            r = runner.invoke(main, args, catch_exceptions=True, env={"MOCOSIM_CACHE": str(cache)})
            crashed = r.exception is not None and not isinstance(r.exception, SystemExit)
            assert not crashed, (cmd, repr(r.exception))
            assert r.exit_code in (0, 1, 2) and "Traceback" not in r.output, (cmd, r.exit_code, r.output)
            out[cmd] = (r.exit_code, r.output)
    finally:
        os.chdir(home)
    assert os.listdir(cwd) == []
    assert {p.name for p in set(tmp.iterdir()) - before} <= {"x.rrd", "r", "cwd"}
    return out


ATTACHMENT_EDITS = [
    ("scenario.yaml", b"robot: [panda\n"), ("scenario.yaml", b"- 1\n- 2\n"), ("scenario.yaml", b"\xff\xfe"),
    ("scenario.yaml", b"name: x\nrobot: planar2\ncontroller: {law: nope}\n"),
    ("scenario.yaml", b"a: &a [1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b]\n"
                      b"d: &d [*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d]\nf: [*e,*e,*e,*e,*e,*e,*e,*e]\n"),
    ("plant_model.json", b"{not json"), ("plant_model.json", b"[1, 2, 3]"), ("plant_model.json", b'{"urdf": 5}'),
    ("plant_model.json", b'{"name": "x"}'),
    ("controller_model.json", b"{not json"),
    ("resolved_parameters.json", b"{not json"), ("resolved_parameters.json", b"[1]"),
    ("resolved_parameters.json", b'{"controller": [1, 2]}'),
    ("resolved_parameters.json", b'{"controller": {"Kd": "abc", "Lambda": [1, 2, 3, 4]}}'),
    ("resolved_parameters.json", b'{"plant": {"friction": "x", "v_eps": [1, 2]}}'),
    ("robot.urdf", b"<robot"), ("robot.urdf", b"<robot name='r'><link name='a'/></robot>"),
]


@pytest.mark.parametrize("name, data", ATTACHMENT_EDITS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(ATTACHMENT_EDITS)])
def test_an_edited_attachment_is_an_exit_code_never_a_traceback(tmp_path, cache, good_log, name, data):
    crafted = rewrite_log(good_log, tmp_path / "crafted.mcap", attachments={name: data})
    outcome = _outcomes(crafted, tmp_path, cache)
    assert outcome["info"][0] == 0  # info still describes it


METADATA_EDITS = [
    ("run", {"status": "completed", "steps": "abc", "t_end_ns": "-5", "wall_s": "x"}),
    ("run", {"status": "completed", "t_end_ns": str(2 ** 70)}),
    ("run", {}),
    ("mocosim", {"law": "nope", "period_ns": "-1", "duration_ns": "1e99"}),
    ("mocosim", {"law": "adaptive_slotine_li", "resumed_from_ns": "soon", "overrides": "{bad json"}),
    ("mocosim", {}),
    ("fmus", {"plant": "0" * 64}),
    ("versions", {"mocosim": "\x00" * 10}),
]


@pytest.mark.parametrize("record, data", METADATA_EDITS, ids=[f"{r}-{i}" for i, (r, _) in enumerate(METADATA_EDITS)])
def test_edited_metadata_is_an_exit_code_never_a_traceback(tmp_path, cache, good_log, record, data):
    crafted = rewrite_log(good_log, tmp_path / "crafted.mcap", metadata={record: data})
    _outcomes(crafted, tmp_path, cache)


def _foreign_mcap(path: Path, stamps) -> Path:
    """A log written by the `mcap` package's Writer: JointState and Float64MultiArray channels,
    no metadata of ours."""
    from mcap.writer import Writer

    from mocosim.pipeline.log.ros2 import float64_array_template, joint_state_template

    js = joint_state_template(["a", "b"], (True, True, True))
    fa = float64_array_template(None, 1)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        s1 = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        c1 = w.register_channel("/joint_states", "cdr", s1)
        s2 = w.register_schema("std_msgs/msg/Float64MultiArray", "ros2msg", b"")
        c2 = w.register_channel("/controller/V", "cdr", s2)
        for t in stamps:
            w.add_message(c1, log_time=t, publish_time=t, data=bytes(js.encode(t % 10 ** 18, [0.1, 0.2], [0.0, 0.0],
                                                                                      [1.0, 2.0])))
            w.add_message(c2, log_time=t, publish_time=t, data=bytes(fa.encode(t, [3.0])))
        w.finish()
    return path


@pytest.mark.parametrize("stamps", [[0, 1_000_000, 2_000_000], [2 ** 63 - 1, 5, 0], [3, 3, 3]])
def test_a_foreign_mcap_is_described_and_refused_as_not_ours(tmp_path, cache, stamps):
    log = _foreign_mcap(tmp_path / "foreign.mcap", stamps)
    outcome = _outcomes(log, tmp_path, cache)
    assert outcome["info"][0] == 0 and "/joint_states" in outcome["info"][1]
    for cmd in ("validate", "replay"):
        assert outcome[cmd][0] == 2 and "not a mocosim log" in outcome[cmd][1], outcome[cmd]


def test_fuzz_truncations_and_byte_flips_of_a_real_log(tmp_path, cache, good_log):
    """Truncation at random offsets and bit flips inside each attachment and metadata record
    (seeded): every command ends with exit 0, 1 or 2, no traceback; a flip inside an attachment
    is reported by its CRC."""
    data = good_log.read_bytes()
    recs, pos = [], 8
    while pos + 9 <= len(data):
        op, length = data[pos], struct.unpack("<Q", data[pos + 1:pos + 9])[0]
        recs.append((op, pos, length))
        pos += 9 + length
        if op == 0x02:
            break
    targets = [(op, p, n) for op, p, n in recs if op in (0x09, 0x0C)]
    assert {op for op, _, _ in targets} == {0x09, 0x0C}
    rng = random.Random(7)
    for trial in range(40):
        b = bytearray(data)
        if trial % 4 == 0:
            b = b[:rng.randrange(8, len(b))]
        else:
            op, p, n = targets[trial % len(targets)]
            at = p + 9 + rng.randrange(n - 4 if op == 0x09 else n)
            b[at] ^= 1 << rng.randrange(8)
        f = tmp_path / f"t{trial}.mcap"
        f.write_bytes(b)
        outcome = _outcomes(f, tmp_path, cache)
        if trial % 4 and targets[trial % len(targets)][0] == 0x09:
            assert "fails its CRC" in outcome["info"][1] and outcome["validate"][0] == 2


@pytest.mark.parametrize("constant", ["q_d", "dq_d", "ddq_d"])
def test_a_declared_constant_that_is_not_n_numbers_names_the_log_and_the_constant(tmp_path, good_log, constant):
    """A log without /reference whose claims.json declares the reference as constants: each one that
    is not n numbers is refused with the log's name and which constant (the validator's message,
    exit 2), never an exception of numpy."""
    import json

    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.log import log_contract as LC
    from mocosim.pipeline.validation.validate import validate_log

    claims = {"declared": {}, "constants": {"q_d": [0.3, 0.5], constant: [1.0, 2.0, 3.0]}}  # planar2: 2 joints
    crafted = rewrite_log(good_log, tmp_path / "crafted.mcap", attachments={LC.CLAIMS: json.dumps(claims).encode()},
                          drop_topics=(LC.REFERENCE, LC.unit_topic("trajectory", "ddq_d")))
    with pytest.raises(UserError) as err:
        validate_log(crafted)
    assert (err.value.file, err.value.detail) == (str(crafted), f"the log's claims.json: {constant} is not 2 numbers")
