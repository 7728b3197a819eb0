"""`tsla train`: data pairing from bags, CSV end to end, draw, error definition, errors."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from bags import write_teacher_bag

from tsla_controllers.anfis import read_model
from tsla_plant.dynamics import to_deviation
from tsla_tools.cli.main import main
from tsla_tools.errors import ExcitationError, TrainDataError
from tsla_tools.training import data as training_data
from tsla_tools.training.draw import draw_sets, error_percent
from tsla_tools.training.records import TrainingSummary, read_training
from tsla_tools.training.trainer import train_from_dataset

K = np.array([-34.641, -20.726, 67.034, 13.088])


def lqr_samples(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Measured states [x, xdot, theta, thetadot] near upright and u = -K dev + noise."""
    rng = np.random.default_rng(seed)
    dev = rng.uniform([-0.5, -1.0, -0.3, -1.5], [0.5, 1.0, 0.3, 1.5], size=(n, 4))
    states = dev.copy()
    states[:, 2] += math.pi
    return states, -dev @ K + 0.01 * rng.standard_normal(n)


def write_csv(path: Path, n: int, seed: int = 0, scale: float = 1.0) -> Path:
    states, u = lqr_samples(n, seed)
    dev = np.array([to_deviation(s) for s in states])
    if scale != 1.0:  # an undisturbed run: states and commands at the round-off level
        dev, u = dev * scale, -(dev * scale) @ K
    rows = ["x,xdot,phi,phidot,force"] + [",".join(repr(float(v)) for v in (*d, f))
                                          for d, f in zip(dev, u)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_csv_end_to_end_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path = write_csv(tmp_path / "data.csv", 300)
    out = tmp_path / "models" / "anfis.json"
    rc = main(["train", "--csv", str(csv_path), "-o", str(out), "--epochs", "6",
               "--train", "200", "--check", "50", "--seed", "3", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    doc = json.loads(cap.out)
    assert doc["schema"] == "tsla-training/1"
    summary = TrainingSummary.from_dict(doc)  # the --json object is the training record
    assert summary.epochs_requested == 6 and summary.epochs_run == 6
    assert len(summary.train_rmse) == 6 and len(summary.check_rmse) == 6
    assert summary.n_train == 200 and summary.n_check == 50 and summary.model == str(out)
    assert summary.excitation.identifiable and summary.excitation.rank == 80
    # ... and the model file's metadata, read back through the same record
    assert read_training(out) == summary
    # progress: one line per epoch on stderr
    lines = [ln for ln in cap.err.splitlines() if ln.startswith("epoch ")]
    assert len(lines) == 6 and "train RMSE" in lines[0] and "step size 0.01" in lines[0]
    model = read_model(out).model
    assert model.input_names == ["x", "xdot", "phi", "phidot"] and model.n_rules == 16
    assert [src.path for src in summary.sources] == [str(csv_path)]
    assert summary.sources[0].samples == 300 and summary.seed == 3
    assert summary.learning_curve is not None
    png = Path(summary.learning_curve)
    assert png == out.with_name("anfis_learning.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # error obtained = 100 * min checking RMSE / range of the target in the drawn samples
    lo, hi = summary.force_range
    assert summary.error_percent == pytest.approx(100 * min(summary.check_rmse) / (hi - lo))
    assert summary.error_percent < 1.0  # mostly linear target, noise 0.01 N
    # same seed, same model
    out2 = tmp_path / "again.json"
    assert main(["train", "--csv", str(csv_path), "-o", str(out2), "--epochs", "6", "--train",
                 "200", "--check", "50", "--seed", "3", "-q", "--no-plot"]) == 0
    X = np.random.default_rng(0).uniform(-0.3, 0.3, (20, 4))
    np.testing.assert_array_equal(read_model(out2).model.evaluate(X), model.evaluate(X))
    assert not out2.with_name("again_learning.png").exists()


def test_text_summary_and_check_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path = write_csv(tmp_path / "d.csv", 150)
    chk = write_csv(tmp_path / "c.csv", 30, seed=1)
    out = tmp_path / "m.fis"
    rc = main(["train", "--csv", str(csv_path), "--check-csv", str(chk), "-o", str(out),
               "--epochs", "3", "-q"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "error obtained:" in cap.out and "checking RMSE / range of the target" in cap.out
    assert "training 150, checking 30" in cap.out
    assert "only 150 training samples for the requested 500" in cap.err
    assert out.read_text().startswith("[System]")
    assert read_model(out).model.n_rules == 16


def test_draw_sets() -> None:
    tr, ck, note = draw_sets(1000, 500, 91, seed=4)
    assert len(tr) == 500 and len(ck) == 91 and note is None
    assert len(set(tr.tolist()) | set(ck.tolist())) == 591  # distinct samples
    tr2, ck2, _ = draw_sets(1000, 500, 91, seed=4)
    assert tr.tolist() == tr2.tolist() and ck.tolist() == ck2.tolist()
    assert draw_sets(1000, 500, 91, seed=5)[0].tolist() != tr.tolist()
    tr, ck, note = draw_sets(300, 500, 100, seed=0)
    assert (len(tr), len(ck)) == (250, 50) and note is not None and "only 300" in note
    assert sorted(tr.tolist() + ck.tolist()) == list(range(300))


def test_error_percent_definition() -> None:
    assert error_percent(0.5, np.array([-10.0, 0.0, 15.0])) == pytest.approx(2.0)
    assert math.isnan(error_percent(0.5, np.array([1.0, 1.0])))


# ------------------------------------------------------------------------- bags (stub)
class Msg:
    def __init__(self, topic: str, msg: Any, t: int) -> None:
        self.topic, self.msg, self.log_time_ns, self.publish_time_ns = topic, msg, t, t
        self.type = type(msg).__name__


class StubReader:
    """The BagReader API (context manager, messages(), truncated/error/messages_read)."""

    bags: ClassVar[dict[str, tuple[list[Msg], bool]]] = {}

    def __init__(self, path: str) -> None:
        self.items, self.cut = self.bags[path]
        self.truncated, self.messages_read = False, 0
        self.error: str | None = None

    def __enter__(self) -> StubReader:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def messages(self, topics: Any = None) -> Iterator[Msg]:
        for m in self.items:
            self.messages_read += 1
            yield m
        if self.cut:
            self.truncated, self.error = True, "chunk 7 is damaged"


def stub_bag(n: int, seed: int, extra: bool = False) -> list[Msg]:
    from tsla_msgs_py.convert import force_to_wrench, state_to_joint_state

    states, u = lqr_samples(n, seed)
    out: list[Msg] = []
    for k, (s, f) in enumerate(zip(states, u)):
        ns = 10_000_000 + k * 5_000_000
        out.append(Msg("/joint_states", state_to_joint_state(s, ns, float(f)), ns))
        out.append(Msg("/controllers/lqr/cmd_force", force_to_wrench(float(f), ns), ns + 1))
        out.append(Msg("/controllers/pid/cmd_force", force_to_wrench(99.0, ns), ns + 1))
    if extra:
        out.append(Msg("/controllers/lqr/cmd_force", force_to_wrench(5.0, 1), 2))  # no state
        out.append(Msg("/joint_states", state_to_joint_state(states[0], 10_000_000, 0.0), 3))
    return out


def test_bag_pairing_with_stub_reader() -> None:
    StubReader.bags = {"a": (stub_bag(30, 0, extra=True), False), "b": (stub_bag(20, 1), True)}
    data = training_data.load_bags(["a", "b"], teacher="lqr", reader_factory=StubReader)
    assert data.n == 50 and data.input_names == ("x", "xdot", "phi", "phidot")
    states, u = lqr_samples(30, 0)
    np.testing.assert_allclose(data.X[:30], [to_deviation(s) for s in states], atol=1e-15)
    np.testing.assert_allclose(data.y[:30], u, atol=1e-12)  # the lqr command, not pid's
    a, b = data.sources
    assert a.samples == 30 and a.duplicates == 1 and a.commands == 31
    assert b.truncated and b.error is not None and "chunk 7 is damaged" in b.error
    assert any("b: bag is truncated" in n and "20 command/state pairs" in n for n in data.notes)


def test_too_few_pairs_is_a_clear_error(tmp_path: Path) -> None:
    StubReader.bags = {"small": (stub_bag(40, 0), True), "none": (stub_bag(0, 0), False)}
    data = training_data.load_bags(["small"], reader_factory=StubReader)
    with pytest.raises(TrainDataError, match="too few for 2\\^4 = 16 rules with 80"):
        train_from_dataset(data, tmp_path / "m.json", epochs=2)
    with pytest.raises(TrainDataError, match="no command/state pairs"):
        training_data.load_bags(["none"], reader_factory=StubReader)


# ------------------------------------------------------------------------- bags (real)
def write_real_bag(directory: Path, n: int, chunk_size: int | None = None) -> Path:
    states, u = lqr_samples(n, 2)
    return write_teacher_bag(directory, states, u, chunk_size=chunk_size)


def test_real_bag_end_to_end_and_truncated(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("tsla_tools.bag.writer")
    bag = write_real_bag(tmp_path / "run1", 400, chunk_size=8192)
    out = tmp_path / "m.json"
    rc = main(["train", str(bag), "-o", str(out), "--epochs", "3", "--train", "200",
               "--check", "40", "--json", "-q"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    summary = TrainingSummary.from_dict(json.loads(cap.out))
    assert summary.n_available == 400 and summary.n_train == 200
    meta = read_training(out)
    assert meta == summary
    assert meta.source_kind == "bag" and meta.teacher == "lqr"
    assert meta.sources[0].samples == 400 and not meta.sources[0].truncated
    # cut the file: training goes on with what could be read, and says so
    mcap = next(bag.glob("*.mcap"))
    raw = mcap.read_bytes()
    mcap.write_bytes(raw[: int(len(raw) * 0.7)])
    rc = main(["train", str(bag), "-o", str(out), "--epochs", "2", "--train", "150",
               "--check", "20", "-q", "--overwrite"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "bag is truncated" in cap.err and "command/state pairs from it" in cap.err


def test_cli_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path = write_csv(tmp_path / "d.csv", 100)
    assert main(["train", "--csv", str(csv_path), "-o", str(tmp_path / "m.txt")]) == 2
    assert "must end in .json" in capsys.readouterr().err
    assert main(["train", "x.mcap", "--csv", str(csv_path), "-o", "m.json"]) == 2
    assert "either BAG... or --csv" in capsys.readouterr().err
    assert main(["train", str(tmp_path / "missing"), "-o", "m.json"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["train", str(csv_path), "-o", str(tmp_path / "m.json")]) == 2  # positional
    assert f"is a CSV file, not a bag: give it as --csv {csv_path}" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b,y\n1,2,3\n1,oops,3\n")
    assert main(["train", "--csv", str(bad), "-o", str(tmp_path / "m.json")]) == 2
    assert "line 3, column 'b': 'oops' is not a number" in capsys.readouterr().err
    bad.write_text("1,2,3\n4,5,6\n")
    assert main(["train", "--csv", str(bad), "-o", str(tmp_path / "m.json")]) == 2
    assert "add a header row" in capsys.readouterr().err


def test_an_output_training_could_not_write_is_refused_before_any_epoch(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path = write_csv(tmp_path / "d.csv", 100)
    base = ["train", "--csv", str(csv_path), "--epochs", "2", "--train", "100", "--check",
            "0", "--mfs", "2"]
    mine = tmp_path / "m.json"
    mine.write_text("a model of the user's own")
    assert main([*base, "-o", str(mine)]) == 2
    cap = capsys.readouterr()
    assert f"{mine} already exists: give --overwrite" in cap.err and "epoch" not in cap.err
    assert mine.read_text() == "a model of the user's own"
    inside_a_file = csv_path / "sub" / "m.json"  # a folder is created, a file is not one
    assert main([*base, "-o", str(inside_a_file)]) == 2
    cap = capsys.readouterr()
    assert f"{csv_path} is not a folder" in cap.err and "epoch" not in cap.err
    assert main([*base, "-o", str(tmp_path)]) == 2  # a folder: refused, not written into
    assert main([*base, "-o", str(mine), "--overwrite", "--no-plot"]) == 0
    assert json.loads(mine.read_text())["format"]


# ------------------------------------------------------------------------- excitation
def test_undisturbed_data_are_refused_unless_forced(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Inputs at the round-off level (an undisturbed upright run): rank-deficient."""
    flat = write_csv(tmp_path / "flat.csv", 600, scale=1e-13)
    out = tmp_path / "m.json"
    assert main(["train", "--csv", str(flat), "-o", str(out), "--epochs", "2", "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1  # one clear line
    assert "cannot determine the ANFIS" in err and "rank" in err and "--force" in err
    assert not out.exists()
    data = training_data.load_csv(flat)
    with pytest.raises(ExcitationError, match=r"has rank (\d+) \(condition"):
        train_from_dataset(data, out, epochs=2, plot=False)
    forced = train_from_dataset(data, out, epochs=2, plot=False, force=True)
    assert forced.forced and not forced.excitation.identifiable
    assert forced.excitation.rank < forced.excitation.parameters == 80
    assert any("--force" in n for n in forced.notes)
    assert read_training(out) == forced
    # the same law on excited data is identifiable, and the rank is independent: the
    # number of singular values of the design matrix above numpy's tolerance
    good = train_from_dataset(training_data.load_csv(write_csv(tmp_path / "ok.csv", 600)),
                              tmp_path / "ok.json", epochs=2, plot=False)
    assert good.excitation.identifiable and not good.forced
    assert good.excitation.condition < 1e8 < forced.excitation.condition


def test_excitation_rank_matches_an_independent_regressor() -> None:
    """The rank is that of the rows wbar_j(x) [x, 1], built here from the MFs by hand."""
    from tsla_controllers.anfis.model import genfis_grid
    from tsla_tools.training.excitation import measure_excitation

    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (300, 2))
    X[:, 1] *= 1e-15  # the second input carries no information
    y = X[:, 0]
    exc = measure_excitation(X, y, n_mfs=2, mf="gbellmf", input_names=("a", "b"))
    m = genfis_grid(X, 2, "gbellmf", y)
    mu = []
    for i in range(2):
        a, b, c = m.mf_params[i].T
        mu.append(1.0 / (1.0 + np.abs((X[:, i:i + 1] - c) / a) ** (2 * b)))
    w = np.stack([mu[0][:, j] * mu[1][:, k] for j in range(2) for k in range(2)], axis=1)
    wbar = w / w.sum(axis=1, keepdims=True)
    rows = np.hstack([wbar[:, r:r + 1] * np.hstack([X, np.ones((300, 1))]) for r in range(4)])
    assert exc.parameters == 12 and exc.rank == np.linalg.matrix_rank(rows) < 12
    assert exc.inputs[1].span < 1e-14 and not exc.identifiable


@pytest.mark.parametrize(("flag", "value", "span"), [
    ("--epochs", "1000000000", "[1, 10000]"), ("--epochs", "0", "[1, 10000]"),
    ("--mfs", "9", "[2, 6]"), ("--train", "0", "[1, 1e+07]"), ("--check", "-1", "[0, 1e+07]"),
    ("--seed", str(2**32), "[0, 4.29497e+09]"), ("--epochs", "2.5", "not a whole number"),
])
def test_training_options_are_bounded_as_the_scenario_bounds_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str,
        span: str) -> None:
    from tsla_tools.training import limits

    assert limits.EPOCHS == (1, 10_000) and limits.MFS == (2, 6)  # the scenario's, by hand
    out = tmp_path / "m.json"
    with pytest.raises(SystemExit) as exc:
        main(["train", "--csv", str(tmp_path / "none.csv"), "-o", str(out), flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: '{value}'" in err and span in err, err
    assert not out.exists()
