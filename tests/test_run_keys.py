"""Run keys are how a store finds its runs again: reshaping configs or switches must not
change them while the numbers stay the same. The keys below are literal, so a change that
moves them fails here, whatever the manifest says. Where the numbers do change, bump
`ALGORITHM_VERSIONS` (tl_core/runs/spec.py), rebuild static/ and update these pins."""

from __future__ import annotations

import dataclasses
import json

import pytest

from tl_core import presets, shipped
from tl_core.envs.vector import ENVPOOL_TASKS, envpool_available
from tl_core.runs.spec import specs_for
from tl_core.time_limits import Switches

AGENTS = ("standard", "ta", "peb", "ta+peb")

# seed 0 of every preset with its own settings, for each agent in AGENTS' order
PRESET_KEYS = {
    "ant": (
        "b505f756ae0092e9b5af59a5",
        "b04ddd8c0d3b75f33b1a1e6a",
        "3791fa796358855f21b68593",
        "4f834a382704d4b4e2ebd0f0",
    ),
    "cube-pusher-peb": (
        "1480310dbf795f389914f1e9",
        "6a10942b884c8a01bbf8023d",
        "d72445126fcace3e10011488",
        "857df26049839a551e60678f",
    ),
    "difficult-gridworld-replay": (
        "1adc6ec849a5901598335363",
        "e1008e46cffa2759811aa09c",
        "ab154bdc20e81897d953c313",
        "a0c8226989da838da40094ec",
    ),
    "halfcheetah": (
        "bf88d005cca214237efc75c6",
        "ce829fd991b47272c1d0af0d",
        "7bad09cb9994eef2c86810fd",
        "0583ce984f30fd2e9955b517",
    ),
    "hopper": (
        "da1f9c62c9be0c5105f4f34c",
        "70011c22c1c10708d7485a3d",
        "fe49cd5612da5bcb24ce8545",
        "d13cc371e573632fe17adc56",
    ),
    "hopper-peb": (
        "3aea40ee935322cecfcd930c",
        "e1b33d1746ead9f81af01726",
        "ec9049bdc1ed091c9f6bef14",
        "b649a7dd02005e7a4ce08b9c",
    ),
    "hopper-photo-finish": (
        "56123f1ecf7756bf4e3110ac",
        "cbf4651e46ff31da2ae58717",
        "8ed776d2e1aa17c2cea1f2b5",
        "c5cc43edee2da624961e6524",
    ),
    "humanoid": (
        "69c0c777349f463576ab1fb6",
        "31b9972e987c3b0b1b88979a",
        "d678e07435c97c9c7fa94d33",
        "0a180227b6901d64ac2eadec",
    ),
    "humanoidstandup": (
        "cd844d242eb1b514797c3d14",
        "e1b9ba4a07507eee1d5d74b2",
        "177feb787815321c20880223",
        "a6a7d53976416c1e7c9886c6",
    ),
    "inverted-double-pendulum": (
        "810ed358a0e6d0434b470e79",
        "ea7c6ca96c2928c0b70e0de6",
        "45dca5275930fad813941a28",
        "e2d44e3d181341983ca34255",
    ),
    "inverted-pendulum": (
        "ed8baa6dd30f74588fd0141c",
        "efdd1543bdb6abcb3c7e7478",
        "ff9284322e082bed56883a46",
        "65cf31880ca5b36d7fd9bacf",
    ),
    "inverted-pendulum-values": (
        "88dcd869e23af3cb7742041d",
        "c81331a934a893cdf19d3ef5",
        "a7434b9f94fd7653e1bf1647",
        "f60857a890e3d7aa3cf781cc",
    ),
    "last-moment-reinforce": (  # REINFORCE has no PEB: standard and ta only
        "f4848ac0e497a78ff523d3ef",
        "b5ebe6afe335a9624180c0ff",
    ),
    "two-goal-gridworld-reinforce": (
        "f7353a6089710b2d9216e229",
        "7314524e43946c4ac60d9f3b",
    ),
    "last-moment": (
        "99f2884028ca019f27ae3bc4",
        "e5cabf8e67e56be6fd3678e8",
        "8a4e260f98af121707823ac3",
        "48ec5d69b714ce2179405381",
    ),
    "queue-of-cars-ppo": (
        "a14071e794131b1f89029244",
        "a7156becbda691fdd2d7d8d9",
        "74924b30d1ad5f71975a3de7",
        "5888b0cc97210be7049459c4",
    ),
    "queue-of-cars-tabular": (
        "0cb80e00ab7fd82bc33c3f27",
        "9772bf3c967128356473a27d",
        "6028746a946a87b8f548c8ac",
        "253af8e1185fea759e3dfbdf",
    ),
    "reacher": (
        "fd5e9af6de68d8a2159a78a8",
        "e301db0b1e672bf43b191e5f",
        "a36b256e5887da8792cd8de9",
        "9d4a1c9f6ab740c37ac7b9f4",
    ),
    "swimmer": (
        "3304f4a2d49933b7c354de43",
        "d85be21a1a726ed31d90bdec",
        "6597e4827d8ff75f79d92216",
        "7c45c7edf7bff08e9d0d7204",
    ),
    "two-goal-gridworld": (
        "4b7d51db846b8674cbdfe72c",
        "63f37a493f15ed66932f0575",
        "ed2d8408e0148e954b36d97a",
        "cf41486d0f30d3250c027629",
    ),
    "walker-peb": (
        "925ac45e6a39bd7b4de21a00",
        "62c68003911a7466363439d3",
        "b6caadc862f626c2bd5bf94b",
        "c736f2d2a9c0415fbfad3b3e",
    ),
    "walker2d": (
        "b9c9ad290521e2be4dc9bba9",
        "c8213bf5b41f03e9ab9afa74",
        "3a083c6ab70fa74d8de73512",
        "04f2be9b4a1643011f644b9d",
    ),
}
MANIFEST_KEYS = {
    "cube-pusher-peb": "d72445126fcace3e10011488",
    "cube-pusher-standard": "1480310dbf795f389914f1e9",
    "inverted-pendulum-standard": "88dcd869e23af3cb7742041d",
    "inverted-pendulum-ta": "c81331a934a893cdf19d3ef5",
    "mujoco-ta-hopper-gamma0.99": {
        ("standard", 0): "da1f9c62c9be0c5105f4f34c",
        ("ta", 0): "70011c22c1c10708d7485a3d",
    },
    "mujoco-ta-hopper-gamma1": {
        ("standard", 0): "477543cd9e48897befec6a0f",
        ("ta", 0): "bf6a6e5245ed4cd87698ea7f",
    },
    "peb-hopper-peb": "ec9049bdc1ed091c9f6bef14",
    "peb-hopper-standard": "3aea40ee935322cecfcd930c",
    "photo-finish-standard": "56123f1ecf7756bf4e3110ac",
    "photo-finish-ta": "cbf4651e46ff31da2ae58717",
    "queue-of-cars-standard": "a14071e794131b1f89029244",
    "queue-of-cars-ta": "a7156becbda691fdd2d7d8d9",
    "walker-peb-peb": "b6caadc862f626c2bd5bf94b",
    "walker-peb-standard": "925ac45e6a39bd7b4de21a00",
}


def backend_pinned(config):
    """The keys above were made where EnvPool steps its tasks (Linux x86_64)."""
    if getattr(config, "env_backend", None) != "auto":
        return config
    envpool = config.env_id in ENVPOOL_TASKS and not config.env_kwargs
    return dataclasses.replace(config, env_backend="envpool" if envpool else "gymnasium")


def test_every_preset_keeps_its_run_keys():
    assert set(PRESET_KEYS) == set(presets.PRESETS)
    for name, pinned in PRESET_KEYS.items():
        preset = presets.get_preset(name)
        config = backend_pinned(preset.config)
        keys = tuple(
            specs_for(name, preset.kind, config, Switches.parse(agent), [0])[0].key
            for agent in AGENTS[: len(pinned)]
        )
        assert keys == pinned, name


def test_the_manifest_keeps_its_run_keys():
    manifest = {entry["name"]: entry for entry in shipped.load_manifest()["artifacts"]}
    assert set(manifest) == set(MANIFEST_KEYS)
    for name, pinned in MANIFEST_KEYS.items():
        entry = manifest[name]
        if entry["kind"] == "curves":
            runs = json.loads((shipped.STATIC_DIR / entry["path"]).read_text())["runs"]
            assert {(r["agent"], r["seed"]): r["run_key"] for r in runs} == pinned, name
        else:
            assert entry["run_key"] == pinned, name


@pytest.mark.skipif(not envpool_available(), reason="the pinned PPO keys use EnvPool")
def test_the_shipped_artifacts_are_the_pinned_runs_under_todays_code():
    for artifact in shipped.ARTIFACTS:
        assert shipped.artifact_spec(artifact).key == MANIFEST_KEYS[artifact.name], artifact.name
