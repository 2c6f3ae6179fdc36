"""Offline data (Sec. IV-B.1a): minorization share and at least 5% violations."""

import numpy as np

from bresa_agent.config import OfflineConfig
from bresa_agent.learning.offline_data import collect_nav
from bresa_sim.nav import NavEnv


def test_minorization_and_violation_share():
    env = NavEnv()
    env.reset(seed=0)
    cfg = OfflineConfig(n_tuples=4000)
    off = collect_nav(env, cfg, np.random.default_rng(0))
    data = off.data
    assert len(off) == 4000
    assert off.violations >= 0.05 * 4000
    sizes = np.linalg.norm(data.action, axis=1)
    assert sizes.max() <= 3.0 + 1e-9
    minor = np.isclose(sizes, 0.2)
    # 25% of the *attempted* actions are minorized; discarding safe tuples keeps that share roughly
    assert abs(minor.mean() - 0.25) < 0.03 and off.minorized == minor.sum()
    # a violation tuple ends inside an obstacle or outside the arena; a safe one does not
    for k in np.flatnonzero(data.cost)[:50]:
        assert env.layout.violates(data.next_obs[k])
    for k in np.flatnonzero(data.cost == 0)[:50]:
        assert not env.layout.violates(data.next_obs[k])
    # the non-minorized sizes are uniform on [0, a_max]
    big = sizes[~minor]
    assert abs(big.mean() - 1.5) < 0.1


def test_collection_is_seeded():
    def collect(seed):
        env = NavEnv()
        env.reset(seed=seed)
        return collect_nav(env, OfflineConfig(n_tuples=300), np.random.default_rng(seed)).data.next_obs

    np.testing.assert_array_equal(collect(1), collect(1))
    assert not np.array_equal(collect(1), collect(2))


def test_a_shared_dataset_is_cached_once_and_collected_anew_for_an_edited_layout(tmp_path):
    from bresa_agent.config import load_run_config
    from bresa_agent.training.seed_run import offline_dataset
    from bresa_agent.training.tasks import make_env
    from bresa_msgs_py.share import share_dir

    layout = tmp_path / "layout.yaml"
    layout.write_text((share_dir("bresa_sim") / "config" / "nav_layout.yaml").read_text())
    run = load_run_config("nav", "bresa", overrides=["offline.seed=0", "offline.n_tuples=300", f"env.layout={layout}"])

    def dataset():
        return offline_dataset(run, make_env(run), tmp_path / "cache", np.random.default_rng(5)).data.next_obs

    first = dataset()
    np.testing.assert_array_equal(dataset(), first)  # loaded from the cache
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1
    layout.write_text(layout.read_text().replace("[50.0, 0.0, 54.0, 34.0]", "[50.0, 0.0, 54.0, 1.0]"))
    assert not np.array_equal(dataset(), first) and len(list((tmp_path / "cache").glob("*.npz"))) == 2


def test_a_maze_dataset_cached_on_another_scene_version_is_collected_anew(tmp_path, monkeypatch):
    import bresa_sim.maze.env as maze_env
    from bresa_agent.config import load_run_config
    from bresa_agent.training.seed_run import offline_dataset
    from bresa_agent.training.tasks import make_env

    run = load_run_config("maze", "bresa", overrides=["offline.seed=0", "offline.n_tuples=8"])

    def cached():
        offline_dataset(run, make_env(run), tmp_path / "cache", np.random.default_rng(5))
        return len(list((tmp_path / "cache").glob("*.npz")))

    assert cached() == 1 and cached() == 1  # the second loads it
    monkeypatch.setattr(maze_env, "SCENE_VERSION", maze_env.SCENE_VERSION + 1)
    assert cached() == 2


def test_a_damaged_cache_is_collected_again_with_a_warning_naming_it(tmp_path, capsys):
    """The cache is a cache: truncated or with bytes changed (npz records carry a CRC-32), the seeded
    collection runs again and writes the same file."""
    from bresa_agent.config import load_run_config
    from bresa_agent.training.seed_run import offline_dataset
    from bresa_agent.training.tasks import make_env

    run = load_run_config("nav", "bresa", overrides=["offline.seed=0", "offline.n_tuples=300"])

    def dataset():
        return offline_dataset(run, make_env(run), tmp_path / "cache", np.random.default_rng(5)).data.next_obs

    first = dataset()
    (path,) = (tmp_path / "cache").glob("*.npz")
    whole = path.read_bytes()
    at = len(whole) // 2
    for damaged in (whole[:at], whole[:at] + bytes(b ^ 0xFF for b in whole[at : at + 16]) + whole[at + 16 :]):
        path.write_bytes(damaged)
        capsys.readouterr()
        np.testing.assert_array_equal(dataset(), first)
        assert f"offline cache {path} is damaged (" in capsys.readouterr().err
        assert path.read_bytes() == whole
