"""config.py: every field of every config is reachable from the CLI, values are typed, bad ones are one
sentence with exit 2 before anything is written."""

from __future__ import annotations

import dataclasses
import math
import typing

import pytest

from smoothpolicy import config
from smoothpolicy.algorithms.gail import GAILConfig
from smoothpolicy.algorithms.ppo import PPOConfig
from smoothpolicy.algorithms.trpo import TRPOConfig
from smoothpolicy.algorithms.veronica import VeronicaConfig
from smoothpolicy.cli import build_parser, main
from smoothpolicy.runio import UsageError
from smoothpolicy.sb3.run import SB3Config

ENV = "InvertedPendulum-v5"
COMMANDS = {
    "train veronica": (VeronicaConfig, ["train", "veronica", "--task", "cartpole-swingup"], {"algorithm"}),
    "train bc": (VeronicaConfig, ["train", "bc", "--task", "cartpole-swingup"], {"algorithm"}),
    "train gail": (GAILConfig, ["train", "gail", "--env", ENV], {"lambda1", "lambda2", "trpo.env_id"}),
    "train spacil": (GAILConfig, ["train", "spacil", "--env", ENV], {"trpo.env_id"}),
    "train ppo": (PPOConfig, ["train", "ppo", "--task", "kuka3-reach"], {"algorithm", "matched_run"}),
    "expert": (TRPOConfig, ["expert", "--env", ENV], {"env_id"}),
    "train sb3-ppo": (SB3Config, ["train", "sb3-ppo"], {"algorithm"}),
    "train sb3-sac": (SB3Config, ["train", "sb3-sac"], {"algorithm"}),
}


def _get(cfg, dotted: str):
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _other_value(name: str, hint, current):
    """A valid value of the field other than ``current``, as the text a user would type."""
    inner, _ = config._optional(hint)
    if typing.get_origin(inner) is typing.Literal:
        choices = [c for c in typing.get_args(inner) if c != current and c != "cuda"]
        return choices[0] if choices else None
    if inner is bool:
        return str(not current).lower()
    if inner is int:  # (abs: -1, gSDE's "once per rollout", goes to 2, not to the invalid 0)
        return str(abs(current or 0) + 1)
    if inner is float:
        return "1.0" if math.isinf(current) else str(current / 2 if current else 0.5)
    if typing.get_origin(inner) is tuple:
        return "3,5"
    if inner is str:
        return {"task": "kuka3-reach", "activation": "relu", "address": "auto"}.get(
            name.split(".")[-1], "x.npz"
        )
    raise AssertionError(f"no test value for {name} ({hint})")


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_field_of_every_config_is_reachable_from_the_cli(command):
    cls, argv, fixed = COMMANDS[command]
    parser = build_parser()
    base = parser.parse_args([*argv, "--out", "unused"])
    default = base.config(base)
    hints = dict(config.leaf_fields(cls))
    assert set(hints) == {name for name, _ in config.leaf_fields(type(default))}
    for name, hint in hints.items():
        if name in fixed:
            continue
        text = _other_value(name, hint, _get(default, name))
        if text is None:
            continue
        args = parser.parse_args([*argv, "--out", "unused", "--set", f"{name}={text}"])
        cfg = args.config(args)
        expected = config.parse_value(name, text, hint)
        assert _get(cfg, name) == expected, name
        if "." not in name and name != "task":  # a top-level field also has its own --option
            args = parser.parse_args([*argv, "--out", "unused", config.option_name(name), text])
            assert _get(args.config(args), name) == expected, name


def test_every_config_field_is_documented():
    for cls in (VeronicaConfig, GAILConfig, TRPOConfig, PPOConfig, SB3Config):
        docs = config.field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name)]
        assert not missing, (cls.__name__, missing)


def test_veronica_exposes_every_fit_field_including_the_linf_ball():
    from smoothpolicy.algorithms.policy_fit import FitConfig

    assert {f.name for f in dataclasses.fields(FitConfig)} <= {
        f.name for f in dataclasses.fields(VeronicaConfig)
    }
    args = build_parser().parse_args(
        ["train", "veronica", "--task", "cartpole-swingup", "--norm", "linf", "--out", "x"]
    )
    cfg = args.config(args)
    assert cfg.fit_config().norm == "linf" and cfg.fit_config().regularizer().norm == "linf"


@pytest.mark.parametrize(
    "argv, sentence",
    [
        (
            ["train", "veronica", "--task", "cartpole-swingup", "--epochs", "abc"],
            "epochs must be an integer, got 'abc'.",
        ),
        (
            ["train", "veronica", "--task", "cartpole-swingup", "--norm", "l3"],
            "norm must be one of l2, linf, got 'l3'.",
        ),
        (["train", "bc", "--task", "cartpole-swingup", "--set", "nope=1"], "unknown config field 'nope'"),
        (
            ["train", "gail", "--env", ENV, "--set", "trpo.batch_size=0"],
            "batch_size must be an integer >= 1, got 0.",
        ),
        (
            ["train", "spacil", "--env", ENV, "--lambda1", "-1"],
            "lambda1 must be a finite number >= 0, got -1.0.",
        ),
        (["expert", "--env", ENV, "--set", "gamma=2"], "gamma must be in (0, 1], got 2.0."),
        (
            ["expert", "--env", ENV, "--normalize-obs", "maybe"],
            "normalize_obs must be true or false, got 'maybe'.",
        ),
        (["train", "gail", "--env", ENV, "--iterations", "x"], "iterations must be an integer, got 'x'."),
        (["train", "spacil", "--env", ENV, "--seed", "1.5"], "seed must be an integer, got '1.5'."),
        (
            ["train", "ppo", "--task", "kuka3-reach", "--hidden", "64,x"],
            "hidden must be comma-separated integers",
        ),
        (
            ["train", "ppo", "--task", "kuka3-reach", "--set", "steps"],
            "--set 'steps' must look like FIELD=VALUE",
        ),
    ],
)
def test_bad_values_are_one_sentence_exit_2_and_nothing_is_written(tmp_path, capsys, argv, sentence):
    out = tmp_path / "run"
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert sentence in err and err.count("\n") == 1, err
    assert not out.exists()


def test_overrides_parse_by_type_and_presets_are_named_instances():
    cfg = config.apply_overrides(
        TRPOConfig(), {"policy_hidden": "8,8", "normalize_obs": "off", "max_kl": 0.02}
    )
    assert (cfg.policy_hidden, cfg.normalize_obs, cfg.max_kl) == ((8, 8), False, 0.02)
    nested = config.apply_overrides(GAILConfig(), {"trpo.seed": "7", "disc_hidden": "4"})
    assert (nested.trpo.seed, nested.disc_hidden) == (7, (4,))
    assert config.apply_overrides(VeronicaConfig(), {"workers": "none"}).workers is None
    with pytest.raises(UsageError, match="config field 'seed' has no sub-fields"):
        config.apply_overrides(TRPOConfig(), {"seed.x": "1"})
    presets = config.Presets("X", quick=lambda **kw: TRPOConfig(**kw))
    assert presets("quick", seed=3) == TRPOConfig(seed=3) and presets.names == ("quick",)
    with pytest.raises(UsageError, match="--preset must be one of quick, got 'huge'."):
        presets("huge")


@pytest.mark.parametrize("algorithm", ["gail", "spacil"])
def test_the_imitation_seed_iterations_batch_size_are_generated_options_of_the_trpo_fields(algorithm):
    parser = build_parser()

    def cfg(*argv):
        args = parser.parse_args(["train", algorithm, "--env", ENV, "--out", "x", *argv])
        return args.config(args)

    base = cfg()
    assert base.trpo.seed == 0  # the seed the hand-written --seed defaulted to
    for option, name, text in (("--seed", "seed", "3"), ("--iterations", "iterations", "7"),
                               ("--batch-size", "batch_size", "123")):  # fmt: skip
        want = dataclasses.replace(base, trpo=dataclasses.replace(base.trpo, **{name: int(text)}))
        assert cfg(option, text) == cfg("--set", f"trpo.{name}={text}") == want, option  # exactly that field
    assert cfg("--iterations", "7", "--set", "trpo.iterations=9").trpo.iterations == 9  # --set comes last


def test_a_nested_option_takes_its_help_from_the_nested_config_and_must_exist_and_not_shadow():
    import argparse

    from smoothpolicy.commands.train import IMITATION_TRPO_OPTIONS

    p = argparse.ArgumentParser()
    config.add_options(p, GAILConfig, nested=IMITATION_TRPO_OPTIONS)
    helps = {a.option_strings[0]: a.help for a in p._actions if a.option_strings}
    assert helps["--iterations"] == config.field_docs(TRPOConfig)["iterations"] + " (trpo.iterations)"
    with pytest.raises(ValueError, match="no field 'nope'"):
        config.add_options(argparse.ArgumentParser(), GAILConfig, nested=("trpo.nope",))
    with pytest.raises(ValueError, match="would shadow the field 'seed'"):
        config.add_options(argparse.ArgumentParser(), _Outer, nested=("inner.seed",))


@dataclasses.dataclass(frozen=True)
class _Inner:
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class _Outer:  # a nested field named like a top-level one
    inner: _Inner = dataclasses.field(default_factory=_Inner)
    seed: int = 1
