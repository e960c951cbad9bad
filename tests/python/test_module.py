"""Tests of the Python module `cider` (python/), run by CTest (label python):

  PYTHONPATH=build/python CIDER_CONTINUAL=build/examples/continual/cider_continual \
      /usr/bin/python3 tests/python/test_module.py

- learning from Python equals the C++ driver's on the same seed, bit for bit (PointReach and one Bullet stage: success matrix,
  every learner checkpoint tensor, archives, teacher cache), also after an interrupted run resumes;
- env step semantics (reset reproducible, reward, terminated, truncated, info, the operator);
- the learner's step, act, save and load;
- bad input (wrong shape, dtype, NaN, a closed env, an unknown name or field) raises a Python
  exception naming what was expected, never a crash.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

import cider

DRIVER = os.environ.get("CIDER_CONTINUAL", "build/examples/continual/cider_continual")
WORK = os.environ.get("CIDER_TEST_WORK") or tempfile.mkdtemp(prefix="cider-python-test-")
SEED = 3
# Two PointReach stages of the driver's quick preset with 300 env steps each (about a second).
DRIVER_ARGS = ["--suite", "point_reach", "--tasks", "2", "--preset", "quick", "--steps", "300", "--seed", str(SEED)]


def driver(*args):
    done = subprocess.run([DRIVER, "run", *DRIVER_ARGS, *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise AssertionError(f"cider_continual failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return done.stdout


def checkpoint_tensors(directory):
    """{tensor name: (checksum, bytes of its .npy)} of a checkpoint directory."""
    with open(os.path.join(directory, "manifest.json")) as f:
        manifest = json.load(f)
    out = {}
    for t in manifest["tensors"]:
        with open(os.path.join(directory, t["file"]), "rb") as f:
            out[t["name"]] = (t["checksum"], f.read())
    return out, manifest["meta"]


def point_reach_tasks():
    return [cider.point_reach.make(k, num_tasks=2) for k in range(2)]


class DriverEquality(unittest.TestCase):
    """The driver's run and the module's, on the driver's full configuration (--print-config)."""

    @classmethod
    def setUpClass(cls):
        shutil.rmtree(WORK, ignore_errors=True)
        os.makedirs(WORK)
        cls.config = json.loads(driver("--print-config"))
        cls.driver_dir = os.path.join(WORK, "driver")
        driver("--out", cls.driver_dir)
        cls.python_dir = os.path.join(WORK, "python")
        cls.loop = cider.Continual(point_reach_tasks(), config=cls.config, seed=SEED, run_dir=cls.python_dir)
        cls.stages = cls.loop.run()
        cls.loop.write_report(cls.python_dir)

    def test_success_matrix_equals_the_drivers(self):
        mine = cider.read_report(self.python_dir)
        theirs = cider.read_report(self.driver_dir)
        self.assertEqual(mine["success_matrix"]["sets"], theirs["success_matrix"]["sets"])
        for key, value in mine["config"].items():  # the driver's adds the suite's name, size and order
            self.assertEqual(value, theirs["config"][key], key)
        s = self.loop.success_matrix()
        self.assertEqual(s.shape, (2, 2))
        self.assertTrue(np.isnan(s[1, 0]))
        self.assertEqual(s[0, 0], np.mean(theirs["success_matrix"]["sets"][0][0]))
        self.assertEqual([st["training"]["env_steps"] for st in self.stages], [st["env_steps"] for st in theirs["stages"]])

    def test_learner_checkpoint_equals_the_drivers_bit_for_bit(self):
        mine, my_meta = checkpoint_tensors(os.path.join(self.python_dir, "learner"))
        theirs, their_meta = checkpoint_tensors(os.path.join(self.driver_dir, "learner"))
        self.assertEqual(sorted(mine), sorted(theirs))
        self.assertTrue(any(name.startswith("params/actor/") for name in mine))
        for name in mine:
            self.assertEqual(mine[name], theirs[name], name)
        self.assertEqual(my_meta["learner_rng"], their_meta["learner_rng"])
        # The module's learner holds the same parameters as the driver's checkpoint.
        loaded = cider.Learner(cider.point_reach.make(0, 2), config=self.config["rlpd"], seed=SEED)
        loaded.load(os.path.join(self.driver_dir, "learner"))
        groups = ["encoder", "actor", "critic", "temperature", "encoder_target", "critic_target"]
        self.assertEqual(loaded.parameter_hash(groups), self.loop.learner.parameter_hash(groups))
        for group, values in self.loop.learner.parameters().items():
            np.testing.assert_array_equal(values, loaded.parameters()[group])

    def test_archives_and_teacher_cache_equal_the_drivers(self):
        mine, theirs = cider.load_archives(self.python_dir), cider.load_archives(self.driver_dir)
        self.assertEqual([a.task for a in mine], ["reach0", "reach1"])
        self.assertEqual([a.task for a in theirs], ["reach0", "reach1"])
        for a, b in zip(mine, theirs):
            self.assertGreater(len(a), 0)
            self.assertEqual(a.transitions.states.shape, (len(a), 6))
            for field in ["states", "next_states", "actions", "rewards", "terminated", "truncated", "intervened"]:
                np.testing.assert_array_equal(getattr(a.transitions, field), getattr(b.transitions, field), field)
        live = self.loop.archives()
        np.testing.assert_array_equal(live[1].transitions.actions, mine[1].transitions.actions)
        cache = cider.load_teacher_cache(os.path.join(self.python_dir, "teacher_cache"))
        other = cider.load_teacher_cache(os.path.join(self.driver_dir, "teacher_cache"))
        self.assertEqual(cache["teacher_hash"], other["teacher_hash"])
        self.assertEqual(len(cache["tasks"]), 1)  # stage 2 distils from task 1's archive
        self.assertEqual(cache["tasks"][0]["mean"].shape, (len(mine[0]), 2))
        np.testing.assert_array_equal(cache["tasks"][0]["mean"], other["tasks"][0]["mean"])
        np.testing.assert_array_equal(cache["tasks"][0]["log_std"], other["tasks"][0]["log_std"])

    def test_an_interrupted_run_resumes_to_the_drivers_result(self):
        run_dir = os.path.join(WORK, "resumed")
        loop = cider.Continual(point_reach_tasks(), config=self.config, seed=SEED, run_dir=run_dir)

        def interrupt(stage):
            if stage == 1:
                raise KeyboardInterrupt("stopped before stage 2")

        loop.before_stage = interrupt
        with self.assertRaises(KeyboardInterrupt):
            loop.run()
        self.assertEqual(loop.completed_stages, 1)
        resumed = cider.Continual(point_reach_tasks(), config=self.config, seed=SEED, run_dir=run_dir)
        self.assertEqual(resumed.completed_stages, 0)
        resumed.run()
        self.assertEqual(resumed.report()["success_matrix"]["sets"], cider.read_report(self.driver_dir)["success_matrix"]["sets"])
        self.assertEqual(checkpoint_tensors(os.path.join(run_dir, "learner"))[0],
                         checkpoint_tensors(os.path.join(self.driver_dir, "learner"))[0])

    def test_distill_update_in_a_distillation_stage(self):
        loop = cider.Continual(point_reach_tasks(), config=self.config, seed=SEED, run_dir=os.path.join(WORK, "distill"))
        losses, caches = [], []

        def before(stage):
            if stage == 1:
                caches.append(loop.teacher_cache())
                losses.append(loop.distill_update())

        loop.before_stage = before
        with self.assertRaisesRegex(RuntimeError, "outside a retention stage"):
            loop.distill_update()
        loop.run()
        self.assertEqual(len(losses), 1)
        self.assertLess(abs(losses[0]), 1e-4)  # the student starts as the teacher: KL ~ 0
        self.assertEqual(caches[0]["tasks"][0]["mean"].shape[1], 2)


@unittest.skipUnless(cider.bullet.available, "this build has no Bullet")
class BulletDriverEquality(unittest.TestCase):
    """One Bullet stage (socket insertion, 300 env steps of the quick preset): the module's learner
    files and success matrix equal the driver's, bit for bit (the module compiles the Bullet tasks
    again, position-independent)."""

    def test_one_bullet_stage_equals_the_drivers(self):
        args = ["--suite", "bullet", "--order", "0", "--preset", "quick", "--steps", "300", "--seed", "2"]
        done = subprocess.run([DRIVER, "run", *args, "--print-config"], capture_output=True, text=True, check=True)
        config = {k: v for k, v in json.loads(done.stdout).items() if k not in ("suite", "suite_tasks", "order", "extra_clearance_mm")}
        driver_dir, python_dir = os.path.join(WORK, "bullet-driver"), os.path.join(WORK, "bullet-python")
        subprocess.run([DRIVER, "run", *args, "--out", driver_dir], capture_output=True, text=True, check=True)
        loop = cider.Continual([cider.bullet.make("socket_insertion")], config=config, seed=2, run_dir=python_dir)
        loop.run()
        loop.write_report(python_dir)
        self.assertEqual(cider.read_report(python_dir)["success_matrix"], cider.read_report(driver_dir)["success_matrix"])
        mine, theirs = checkpoint_tensors(os.path.join(python_dir, "learner"))[0], checkpoint_tensors(os.path.join(driver_dir, "learner"))[0]
        self.assertEqual(sorted(mine), sorted(theirs))
        for name in mine:
            self.assertEqual(mine[name], theirs[name], name)


class EnvSemantics(unittest.TestCase):
    def test_reset_is_reproducible_and_episodes_end(self):
        env = cider.point_reach.make(0, num_tasks=2, operator=False)
        self.assertEqual((env.name, env.action_dim, env.max_episode_steps), ("reach0", 2, 40))
        np.testing.assert_array_equal(env.reset(7), env.reset(7))
        self.assertFalse(np.array_equal(env.reset(7), env.reset(8)))
        obs = env.reset(7)
        self.assertEqual((obs.shape, obs.dtype), ((6,), np.float32))
        for t in range(1, 41):  # standing still never succeeds: truncated at the time limit, not terminated
            obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
            self.assertEqual((reward, terminated, info["intervened"], info["success"]), (0.0, False, False, False))
            self.assertEqual(truncated, t == 40)
        self.assertIn("distance", info)

    def test_operator_demonstration_reaches_the_goal(self):
        env = cider.point_reach.make(1, num_tasks=2, operator=False)
        env.reset(3)
        for _ in range(40):
            obs, reward, terminated, truncated, info = env.step(env.operator_action())
            if terminated or truncated:
                break
        self.assertTrue(terminated and info["success"])
        self.assertEqual(reward, 1.0)

    def test_operator_takes_over_a_stalled_policy(self):
        env = cider.point_reach.make(0, num_tasks=2)
        self.assertTrue(env.operator_enabled)
        env.reset(1)
        flags = [env.step(np.zeros(2))[4]["intervened"] for _ in range(20)]
        self.assertTrue(any(flags))
        self.assertFalse(flags[0])

    def test_bullet_tasks(self):
        names = cider.bullet.tasks()
        if not cider.bullet.available:
            self.skipTest("this build has no Bullet")
        self.assertEqual(len(names), 6)
        self.assertEqual(names[0], "socket_insertion")
        env = cider.bullet.make("phone_box_closing", operator=False)
        obs = env.reset(5)
        self.assertEqual((obs.shape, env.action_dim), ((48,), 6))
        obs2, reward, terminated, truncated, info = env.step(np.full(6, 0.5))
        self.assertFalse(np.array_equal(obs, obs2))
        np.testing.assert_array_equal(info["action"], np.full(6, 0.5, dtype=np.float32))
        self.assertEqual(env.operator_action().shape, (6,))
        depth = cider.bullet.make("socket_insertion", observation="depth")
        o = depth.reset(1)
        self.assertEqual(o["state"].shape, (27,))
        self.assertEqual((o["wrist_depth"].dtype, o["wrist_depth"].ndim), (np.uint8, 3))
        learner = cider.Learner(depth, config={"batch_size": 8, "model": {"trunk_features": 16}})
        self.assertEqual(learner.act(o).shape, (6,))
        pixels = cider.bullet.make("chip_tray_placement", observation="pixels")
        p = pixels.reset(1)
        self.assertEqual(sorted(p), ["state", "wrist_1", "wrist_2"])
        self.assertEqual((p["wrist_1"].dtype, p["wrist_1"].shape), (np.uint8, (3, 64, 64)))
        self.assertFalse(np.array_equal(p["wrist_1"], p["wrist_2"]))
        with self.assertRaisesRegex(ValueError, "observation must be 'perception', 'depth' or 'pixels', not 'rgb'"):
            cider.bullet.make("socket_insertion", observation="rgb")
        with self.assertRaisesRegex(ValueError, "expected one of|unknown task 'no_such_task'"):
            cider.bullet.make("no_such_task")
        with self.assertRaisesRegex(ValueError, "operator_rules: unknown field .nope."):
            cider.bullet.make("socket_insertion", operator_rules={"nope": 1})


def filled_buffers(env, n=64):
    online, demo = cider.ReplayBuffer(env, 1000), cider.ReplayBuffer(env, 1000)
    obs = env.reset(0)
    rng = np.random.default_rng(0)
    for i in range(n):
        action = rng.uniform(-1, 1, env.action_dim).astype(np.float32)
        nxt, reward, terminated, truncated, info = env.step(action)
        (demo if i % 4 == 0 else online).add(obs, info["action"], reward, nxt, terminated, truncated, info["intervened"])
        obs = env.reset(i + 1) if terminated or truncated else nxt
    return online, demo


class LearnerSteps(unittest.TestCase):
    CONFIG = {"batch_size": 16, "model": {"trunk_features": 16, "actor": {"hidden": [16]}, "critic": {"hidden": [16]}}}

    def test_step_act_save_load(self):
        env = cider.point_reach.make(0, 2, operator=False)
        online, demo = filled_buffers(env)
        self.assertEqual(len(online) + len(demo), 64)
        self.assertEqual(online.states.shape, (len(online), 6))
        self.assertFalse(online.states.flags.writeable)
        a = cider.Learner(env, config=self.CONFIG, seed=5)
        self.assertEqual(a.config["target_entropy"], -1.0)  # the PointReach suite's, as the driver sets it
        before = a.parameters()["actor"].copy()
        stats = a.step(online, demo)
        self.assertTrue(all(np.isfinite(v) for v in stats.values()))
        self.assertFalse(np.array_equal(before, a.parameters()["actor"]))
        path = os.path.join(WORK, "learner-ckpt")
        a.save(path)
        b = cider.Learner(env, config=self.CONFIG, seed=99)
        b.load(path)
        for learner in (a, b):
            learner.step(online, demo)
        self.assertEqual(a.parameter_hash(), b.parameter_hash())
        obs = env.reset(2)
        np.testing.assert_array_equal(a.act(obs), b.act(obs))
        action = a.act(obs, deterministic=False)
        self.assertTrue(np.all(np.abs(action) < 1))


class BadInput(unittest.TestCase):
    def setUp(self):
        self.env = cider.point_reach.make(0, 2)
        self.obs = self.env.reset(1)

    def test_wrong_shape(self):
        with self.assertRaisesRegex(ValueError, r"expected a float32 or float64 array of shape \(2,\), found float64 array of shape \(3,\)"):
            self.env.step(np.zeros(3))
        with self.assertRaisesRegex(ValueError, r"shape \(2,\)"):
            self.env.step(np.zeros((2, 1)))
        learner = cider.Learner(self.env, config=LearnerSteps.CONFIG)
        with self.assertRaisesRegex(ValueError, r"Learner.act\(observation\): expected .* shape \(6,\)"):
            learner.act(np.zeros(5, dtype=np.float32))

    def test_wrong_dtype(self):
        with self.assertRaisesRegex(TypeError, "found int64 array"):
            self.env.step(np.zeros(2, dtype=np.int64))
        with self.assertRaisesRegex(TypeError, "found <U"):
            self.env.step("left")
        with self.assertRaises(TypeError):
            self.env.reset("seven")

    def test_nan(self):
        with self.assertRaisesRegex(ValueError, "reach0: action contains NaN or Inf"):
            self.env.step(np.array([np.nan, 0.0]))
        buf = cider.ReplayBuffer(self.env, 10)
        with self.assertRaisesRegex(ValueError, "NaN|finite"):
            buf.add(self.obs, np.zeros(2), float("nan"), self.obs, False)
        with self.assertRaisesRegex(ValueError, "no NaN"):
            cider.Learner(self.env, config={"gamma": float("nan")})

    def test_closed_env(self):
        self.env.close()
        self.assertTrue(self.env.closed)
        with self.assertRaisesRegex(RuntimeError, "env 'reach0' is closed"):
            self.env.step(np.zeros(2))
        with self.assertRaisesRegex(RuntimeError, "closed"):
            self.env.reset(1)

    def test_step_before_reset(self):
        with self.assertRaisesRegex(RuntimeError, r"step\(\) before reset"):
            cider.point_reach.make(1, 2).step(np.zeros(2))

    def test_unknown_names_and_fields(self):
        with self.assertRaisesRegex(ValueError, "expected 0 <= task < num_tasks"):
            cider.point_reach.make(5, 2)
        with self.assertRaisesRegex(ValueError, "config.*no_such_field"):
            cider.Learner(self.env, config={"no_such_field": 1})
        with self.assertRaisesRegex(ValueError, r"config.rlpd.gamma: expected a value in \[0, 1\]"):
            cider.Continual([self.env], config={"rlpd": {"gamma": 2}}, run_dir=os.path.join(WORK, "bad"))
        with self.assertRaisesRegex(ValueError, "tasks is empty"):
            cider.Continual([], run_dir=os.path.join(WORK, "bad"))
        with self.assertRaises(TypeError):
            cider.Continual(["reach0"], run_dir=os.path.join(WORK, "bad"))
        with self.assertRaisesRegex(RuntimeError, "no such checkpoint directory"):
            cider.load_archive(os.path.join(WORK, "no-such-archive"))

    def test_presets_are_the_drivers(self):
        for preset in ["paper", "quick"]:
            loop = cider.Continual(point_reach_tasks(), preset=preset, run_dir=os.path.join(WORK, "preset-" + preset))
            theirs = json.loads(subprocess.run([DRIVER, "run", "--suite", "point_reach", "--tasks", "2", "--preset", preset, "--print-config"],
                                               capture_output=True, text=True, check=True).stdout)
            for key, value in loop.config.items():  # the driver's adds the suite's name, size and order
                self.assertEqual(value, theirs[key], preset + ": " + key)
        self.assertEqual(loop.config["rlpd"]["model"]["trunk_features"], 64)
        with self.assertRaisesRegex(ValueError, "--preset must be paper or quick, not 'fast'"):
            cider.Continual(point_reach_tasks(), preset="fast", run_dir=os.path.join(WORK, "bad"))

    def test_buffer_mismatch(self):
        learner = cider.Learner(self.env, config=LearnerSteps.CONFIG)
        other = cider.ReplayBuffer(state_dim=3, action_dim=2, capacity=4)
        with self.assertRaisesRegex(ValueError, "differs from the learner's"):
            learner.step(other, other)
        with self.assertRaisesRegex(ValueError, "both buffers are empty"):
            learner.step(cider.ReplayBuffer(self.env, 4), cider.ReplayBuffer(self.env, 4))


if __name__ == "__main__":
    result = unittest.main(exit=False, verbosity=2).result
    sys.exit(0 if result.wasSuccessful() else 1)
