"""``tsla dagger``'s setup: the defaults, a recorded preset, and options given beside it."""

from __future__ import annotations

import math

import pytest

from tsla_tools.cli.dagger import PRESET_NAMES, _config
from tsla_tools.cli.main import build_parser
from tsla_tools.teacher.dagger import PRESETS, DaggerConfig, rest_and_moving


def parsed(*words: str) -> DaggerConfig:
    argv = ["dagger", "--out", "unused", *words]
    return _config(build_parser(argv).parse_args(argv))


def test_without_a_preset_the_setup_is_the_configs_defaults() -> None:
    assert parsed() == DaggerConfig()


def test_a_preset_gives_its_recorded_setup() -> None:
    for name, cfg in PRESETS.items():
        assert parsed("--preset", name) == cfg


def test_an_option_beside_a_preset_replaces_its_value_and_set_adds_a_teacher_parameter(
        ) -> None:
    base = PRESETS["swing"]
    cfg = parsed("--preset", "swing", "--iterations", "6", "--mix", "0.3", "--set",
                 "horizon=50", "--starts", "20,22:-1.5", "--v-max", "10")
    assert (cfg.iterations, cfg.mix, cfg.plant.v_max) == (6, 0.3, 10.0)
    assert cfg.teacher_options == {**base.teacher_options, "horizon": 50}
    assert [(round(math.degrees(s.phi0), 9), s.phidot0) for s in cfg.starts] == [
        (20.0, 0.0), (22.0, -1.5)]
    assert (cfg.teacher, cfg.epochs, cfg.mfs, cfg.duration, cfg.mirror) == (
        base.teacher, base.epochs, base.mfs, base.duration, base.mirror)
    assert parsed("--preset", "swing", "--no-mirror").mirror is False


def test_the_help_names_exactly_the_recorded_presets() -> None:
    assert set(PRESET_NAMES) == set(PRESETS)
    with pytest.raises(SystemExit):
        parsed("--preset", "no-such-preset")


def test_starts_from_rest_every_step_up_to_the_top_and_six_moving_ones() -> None:
    starts = rest_and_moving(2.0, 36.0)
    rest = [round(math.degrees(s.phi0), 9) for s in starts if s.phidot0 == 0.0]
    assert rest == [float(d) for d in range(2, 37, 2)]
    moving = [(round(math.degrees(s.phi0), 9), s.phidot0) for s in starts if s.phidot0]
    assert moving == [(10.0, -1.5), (10.0, 1.5), (20.0, -1.5), (20.0, 1.5), (30.0, -1.5),
                      (30.0, 1.5)]


def test_a_screen_is_every_step_up_to_its_top_and_a_bad_one_is_refused() -> None:
    from tsla_tools.errors import UsageError

    cfg = parsed("--screen", "3:1")
    assert [round(math.degrees(p), 9) for p in cfg.screen] == [1.0, 2.0, 3.0]
    assert len(parsed("--screen", "30").screen) == 60  # 0.5 deg steps
    assert parsed("--preset", "swing", "--screen", "0").screen == ()
    for bad in ("x", "30:0", "200", "1:2"):
        with pytest.raises(UsageError, match="--screen"):
            parsed("--screen", bad)
