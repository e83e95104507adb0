"""The stage registry is the one table: every name it gives resolves, the other views read it, a
training override is one field, and every command that samples takes the same sampling flags."""

import dataclasses
import subprocess
import sys

import pytest

from hoigen.cli import build_parser
from hoigen.models.registry import SPECS, STAGES, by_model_class, spec
from hoigen.train import CHAIN_STAGES, TrainOverrides


def test_every_spec_resolves_to_its_model_config_data_and_loss():
    for s in SPECS:
        model, config = s.model_class, s.config_class
        assert dataclasses.is_dataclass(config) and issubclass(model, __import__("torch").nn.Module)
        assert callable(s.data_fn) and callable(s.loss_fn)
        assert by_model_class(model.__name__) is s
    assert by_model_class("NoSuchModel") is None
    with pytest.raises(ValueError, match="unknown stage 'nope'; choose from goalnet"):
        spec("nope")


def test_the_other_tables_are_views_of_the_registry():
    from hoigen.models.weights import OPTIONAL_STAGES, REQUIRED_STAGES
    from hoigen.train.presets import PRESETS

    assert set(REQUIRED_STAGES) | set(OPTIONAL_STAGES) == set(STAGES)
    assert "single-stage" not in CHAIN_STAGES and "single-stage" in OPTIONAL_STAGES
    for make in PRESETS.values():
        recipes = make()
        assert set(recipes) == set(STAGES)
        for name, (model_cfg, _) in recipes.items():
            assert type(model_cfg) is spec(name).config_class


def test_the_cli_lists_stages_without_importing_torch():
    code = "import sys, hoigen.cli as c; c.build_parser(); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_each_training_override_is_a_train_config_field_and_a_flag():
    from hoigen.train.presets import TrainConfig, preset

    config_fields = {f.name for f in dataclasses.fields(TrainConfig)}
    p = build_parser()
    for f in dataclasses.fields(TrainOverrides):
        assert f.name in config_fields
        flag = f"--{f.name.replace('_', '-')}"
        args = p.parse_args(["train", "motion", "--data", "d", "--out", "o", flag, "1"])
        assert getattr(args, f.name) == 1
    _, tc = preset("tiny", "motion", TrainOverrides(steps=7, foot_weight=2.0))
    assert (tc.steps, tc.foot_weight, tc.ckpt_every) == (7, 2.0, 7)
    with pytest.raises(Exception, match=r"--foot-weight must be in \[0, 100\], got 101"):
        TrainOverrides(foot_weight=101.0)


@pytest.mark.parametrize(
    "command", [["generate", "--out", "o"], ["demo"], ["evaluate", "--out", "o"], ["bench"]]
)
def test_every_command_that_samples_takes_the_sampling_flags(command):
    from hoigen.pipeline.request import sampling_options

    flags = ["--steps", "4", "--precision", "fp32", "--milestone-guidance", "0.7", "--walk-speeds", "1,2"]
    args = build_parser().parse_args([*command, *flags])
    o = sampling_options(vars(args))
    assert (o.steps, o.precision, o.milestone_guidance, o.walk_speeds) == (4, "fp32", 0.7, (1.0, 2.0))
