import pytest

from mac_core.experiments.protocols import PAPER_EXPERIMENTS, paper_config
from mac_core.learning.config import ConfigError, TrainConfig
from mac_core.model.grid import PRESETS, GridSpec


def test_defaults_are_valid_and_documented():
    cfg = TrainConfig()
    assert cfg.methods == ("mac", "vanilla")
    assert cfg.features == "tabular" and cfg.schedule == "constant"
    assert cfg.optimizer == "sgd" and cfg.mlmc_variant == "paper"
    for name in cfg.to_dict():
        assert TrainConfig.help(name), f"field {name} has no docstring line"


@pytest.mark.parametrize(
    "changes, field",
    [
        (dict(t_max=12), "t_max"),
        (dict(t_max=1), "t_max"),
        (dict(t_max=2048), "t_max"),
        (dict(t_max=8.0), "t_max"),
        (dict(method="ppo"), "method"),
        (dict(mlmc_variant="x"), "mlmc_variant"),
        (dict(lr_actor=0.0), "lr_actor"),
        (dict(lr_critic=float("nan")), "lr_critic"),
        (dict(lr_reward="fast"), "lr_reward"),
        (dict(schedule="cosine"), "schedule"),
        (dict(optimizer="adam"), "optimizer"),
        (dict(features="fourier"), "features"),
        (dict(seeds=()), "seeds"),
        (dict(seeds=(1, 1)), "seeds"),
        (dict(seeds=tuple(range(11))), "seeds"),
        (dict(budget=999), "budget"),
        (dict(record_points=5), "record_points"),
        (dict(tau_points=10_000), "tau_points"),
        (dict(map="no-such-preset"), "map"),
        (dict(map="S#G"), "map"),
        (dict(vanilla_rollout=-1), "vanilla_rollout"),
        (dict(optimizer="adagrad", schedule="theory"), "optimizer"),
    ],
)
def test_invalid_values_name_the_field(changes, field):
    with pytest.raises(ConfigError) as e:
        TrainConfig(**changes)
    assert str(e.value).startswith(field + ":")


def test_json_round_trip_with_custom_grid():
    spec = GridSpec.from_text("S.#\n..G", slip=0.1)
    cfg = TrainConfig(map=spec, seeds=(3, 4), budget=5000)
    back = TrainConfig.from_json(cfg.to_json())
    assert back == cfg and back.grid_spec() == spec
    with pytest.raises(ConfigError, match="unknown field"):
        TrainConfig.from_dict({"bogus": 1})


def test_paper_configs():
    a, b = paper_config("fig1a"), paper_config("fig1b")
    assert a.grid_spec() == PRESETS["paper-6x6"] and a.t_max == 8 and a.lr_actor == 0.01 and a.budget == 3_000_000
    assert b.grid_spec() == PRESETS["paper-10x10"] and b.t_max == 16 and b.lr_critic == 0.005 and b.budget == 4_000_000
    assert set(PAPER_EXPERIMENTS) == {"fig1a", "fig1b"}
