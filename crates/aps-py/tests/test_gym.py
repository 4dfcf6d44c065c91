"""aps.gym.PollinationEnv: a valid Gymnasium environment whose reward counts the flowers the
referee judges pollinated, minus the energy spent."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import aps  # noqa: E402
import aps.gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402


@pytest.mark.parametrize("action", ["hop", "motors"])
def test_the_environment_passes_gymnasiums_checker(action: str) -> None:
    with warnings.catch_warnings():
        # The checker's advice (normalised boxes) is not an error.
        warnings.simplefilter("ignore", UserWarning)
        check_env(aps.gym.PollinationEnv(flowers=3, action=action), skip_render_check=True)


def test_hopping_to_every_flower_pollinates_them_all_and_the_reward_says_so() -> None:
    env = gymnasium.make("aps/Pollination-v0", flowers=3).unwrapped
    obs, info = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape and info["pollinated"] == 0
    flowers = aps.Referee(flowers=3, seed=1).flowers()
    # From the survey altitude above the row the camera sees flowers.
    survey = [flowers[0][1], 5.0, env.action_space.high[2]]
    obs, total, *_ = env.step(survey)
    seen = bool(obs[12 + 3] == 1.0)
    for f in flowers:
        pose = f[1:4] + [0.0, 0.0, aps.Referee(flowers=3, seed=1).standoff]
        obs, reward, terminated, truncated, info = env.step(pose)
        total += reward
        seen |= bool(obs[12 + 3] == 1.0)
        assert not truncated
    assert terminated and info["pollinated"] == 3 and info["end"] is None
    s = env.summary()
    assert s["pollinated"] == 3 and s["end"] == {"kind": "completed"}
    # Reward: one per flower, less the energy spent (energy_weight per N²·s).
    np.testing.assert_allclose(total, 3 - 1e-4 * env.energy[0], rtol=1e-9)
    assert 1.5 < total < 3.0
    # The camera saw flowers on the way: detection rows were filled in.
    assert seen
    with pytest.raises(aps.InvalidInputError, match="reset"):
        env.step(flowers[0][1:4])


def test_hovering_away_from_flowers_pollinates_nothing_and_bad_actions_are_refused() -> None:
    env = aps.gym.PollinationEnv(flowers=3)
    env.reset(seed=2)
    x_min, y_min, _ = env.action_space.low
    _, reward, terminated, _, info = env.step([x_min + 0.5, y_min + 0.5, 2.5])
    assert info["pollinated"] == 0 and reward < 0 and not terminated
    with pytest.raises(aps.InvalidInputError, match="action"):
        env.step([1.0, 2.0])
    with pytest.raises(aps.InvalidInputError, match="action"):
        aps.gym.PollinationEnv(action="teleport")
    # Motors off from the start: nothing pollinated, next to no energy (the motors spin down).
    m = aps.gym.PollinationEnv(flowers=3, action="motors")
    m.reset(seed=0)
    _, reward, *_ = m.step(np.zeros(4))
    assert -1e-3 < reward <= 0.0


def test_the_vector_env_steps_many_worlds_in_one_call_and_resets_an_ended_one() -> None:
    from gymnasium.vector import AutoresetMode

    n = 4
    envs = aps.gym.PollinationVecEnv(n, flowers=3, action="motors")
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, infos = envs.reset(seed=10)
    assert obs.shape == (n, 76) and envs.action_space.shape == (n, 4)
    # Motors off, except world 1's: 2 N each against a 5.5 N weight, a climb at ~4.5 m/s².
    hover = np.full((n, 4), 0.0)
    hover[1] = 2.0
    for _ in range(200):
        obs, reward, terminated, truncated, infos = envs.step(hover)
    assert obs.shape == (n, 76) and reward.shape == (n,) and terminated.dtype == bool
    assert infos["time"][0] == pytest.approx(1.0) and not infos["reset"].any()
    assert obs[1, 2] > obs[0, 2] + 1.0, "world 1 climbed, world 0 did not"
    # That thrust for long enough leaves the field (20 m above the survey altitude): that
    # world's episode ends, the next step resets it (its action ignored), the others go on.
    for _ in range(2000):
        obs, reward, terminated, truncated, infos = envs.step(hover)
        if terminated[1]:
            break
    assert terminated[1] and not terminated[0]
    assert envs.summary(1)["end"]["kind"] == "crashed"
    obs, reward, terminated, truncated, infos = envs.step(hover)
    assert infos["reset"][1] and not infos["reset"][0] and reward[1] == 0.0
    assert infos["time"][1] == 0.0 and infos["time"][0] > 1.0
    with pytest.raises(aps.InvalidInputError, match="actions"):
        envs.step(np.zeros((n - 1, 4)))
    # A non-finite action anywhere: refused before any world steps.
    before = envs.step(hover)[4]["time"].copy()
    bad = hover.copy()
    bad[2, 1] = np.nan
    with pytest.raises(aps.InvalidInputError, match="world 2"):
        envs.step(bad)
    np.testing.assert_allclose(envs.step(hover)[4]["time"], before + 0.005, rtol=0, atol=1e-12)
    with pytest.raises(aps.InvalidInputError, match="num_envs"):
        aps.gym.PollinationVecEnv(0)


def test_make_vec_builds_the_native_vector_env() -> None:
    envs = gymnasium.make_vec("aps/Pollination-v0", num_envs=2, vectorization_mode="vector_entry_point", flowers=3)
    assert isinstance(envs, aps.gym.PollinationVecEnv) and envs.num_envs == 2
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 76)
