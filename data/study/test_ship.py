"""Tests of data/study/ship.py: the tables and sidecars come back byte for byte from the committed
records, and a run is reused only when everything it depends on is unchanged.

    python3 data/study/test_ship.py                              # the record tests alone
    EVASION_BIN=target/release/evasion python3 data/study/test_ship.py   # and the reuse smoke runs

The smoke runs train the Q-table for 20k env steps (well under a second each) in a temporary
folder; nothing under the repository is written.
"""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ship  # noqa: E402
import standing  # noqa: E402

BINARY = os.environ.get("EVASION_BIN")


def read(path, mode="r"):
    with open(os.path.join(ship.REPO, path), mode) as f:
        return f.read()


class Records(unittest.TestCase):
    def setUp(self):
        self.records = {learner.name: ship.load_record(ship.REPO, learner) for learner in ship.LEARNERS}

    def test_every_table_is_its_record(self):
        for name, render in ship.TABLES.items():
            path = f"{ship.BY_NAME[name].results}/table.md"
            self.assertEqual("\n".join(render(self.records)) + "\n", read(path), path)

    def test_standing_is_the_records(self):
        self.assertEqual("\n".join(standing.table(self.records)) + "\n", read("data/study/results/ship/standing.md"))

    def test_every_sidecar_is_its_record(self):
        self.assertEqual(ship.check_sidecars(ship.REPO, self.records), [])

    def test_a_drifted_record_is_refused(self):
        run = self.records["pqn"]["runs"][0]
        run["evaluation"] = dict(run["evaluation"], escaped=run["evaluation"]["escaped"] - 1)
        self.assertEqual(ship.check_sidecars(ship.REPO, self.records), [os.path.join(ship.REPO, "policies/slow-3-pqn.json")])


@unittest.skipUnless(BINARY, "EVASION_BIN names no binary")
class Reuse(unittest.TestCase):
    def setUp(self):
        self.root = tempfile.mkdtemp()
        config = os.path.join(self.root, "grid.toml")
        shutil.copyfile(os.path.join(ship.REPO, "data/study/qtable/grid.toml"), config)
        self.config = config
        self.learner = ship.Learner("qtable", "qtable", [ship.Run("slow-3", "tuned", 20000, config, True)])
        self.code = ship.code_version("--digest")

    def tearDown(self):
        shutil.rmtree(self.root)

    def ship(self, code=None):
        record = ship.ship_learner(self.learner, BINARY, self.root, "test", code or self.code, episodes=5)
        return record["runs"][0]["trained_now"]

    def folder(self):
        return os.path.join(self.root, "data/runs/ship/qtable/slow-3-tuned")

    def test_an_unchanged_run_is_reused(self):
        self.assertTrue(self.ship())
        policy = read(os.path.join(self.folder(), "policy.bin"), "rb")
        self.assertFalse(self.ship())
        self.assertEqual(read(os.path.join(self.folder(), "policy.bin"), "rb"), policy)

    def test_an_edited_config_is_trained_again(self):
        self.assertTrue(self.ship())
        with open(self.config, "a") as f:
            f.write("# edited\n")
        self.assertTrue(self.ship())
        self.assertFalse(self.ship())

    def test_other_steps_or_code_are_trained_again(self):
        self.assertTrue(self.ship())
        self.learner.runs[0].steps = 30000
        self.assertTrue(self.ship())
        self.assertTrue(self.ship(code="other code"))

    def test_a_run_without_its_key_is_trained_again(self):
        self.assertTrue(self.ship())
        os.remove(os.path.join(self.folder(), "ship-key"))
        self.assertTrue(self.ship())


@unittest.skipUnless(BINARY, "EVASION_BIN names no binary")
class Guided(unittest.TestCase):
    """A DQN run held towards a policy file (`Run.guide`): 20k env steps, guided by a 2k-step DQN."""

    def setUp(self):
        self.root = tempfile.mkdtemp()
        self.guide = os.path.join(self.root, "guide.bin")
        self.train_guide(seed=1)
        self.learner = ship.Learner("dqn", "dqn", [ship.Run("slow-3", "tuned", 20000, None, True, guide=self.guide)])
        self.code = ship.code_version("--digest")

    def tearDown(self):
        shutil.rmtree(self.root)

    def train_guide(self, seed):
        folder = os.path.join(self.root, f"guide-{seed}")
        subprocess.run([BINARY, "train", "--scenario", "slow-3", "--agent", "dqn", "--seed", str(seed), "--steps",
                        "2000", "--out", folder, "--quiet"], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        shutil.copyfile(os.path.join(folder, "policy.bin"), self.guide)

    def ship(self):
        record = ship.ship_learner(self.learner, BINARY, self.root, "test", self.code, episodes=5)
        return record["runs"][0]

    def test_a_guided_run_names_its_guide_and_follows_its_changes(self):
        run = self.ship()
        self.assertTrue(run["trained_now"])
        self.assertIn(f"--guide {self.guide}", run["command"])
        self.assertFalse(self.ship()["trained_now"])
        self.train_guide(seed=2)
        self.assertTrue(self.ship()["trained_now"])


@unittest.skipUnless(BINARY, "EVASION_BIN names no binary")
class Curriculum(unittest.TestCase):
    """A run that starts from another run's policy (`Run.init`): PQN for 20k env steps a run."""

    def setUp(self):
        self.root = tempfile.mkdtemp()
        self.learner = ship.Learner("pqn", "pqn", [
            ship.Run("slow-4", "tuned", 20000, None, True, init="slow-3-tuned"),
            ship.Run("slow-3", "tuned", 20000, None, True),
        ])
        self.code = ship.code_version("--digest")

    def tearDown(self):
        shutil.rmtree(self.root)

    def ship(self):
        record = ship.ship_learner(self.learner, BINARY, self.root, "test", self.code, episodes=5)
        return {run["name"]: run for run in record["runs"]}

    def test_a_curriculum_starts_from_its_first_stage_and_follows_its_changes(self):
        runs = self.ship()
        self.assertEqual([r.name for r in self.learner.runs], list(runs))  # the record keeps the order
        self.assertTrue(runs["slow-3-tuned"]["trained_now"] and runs["slow-4-tuned"]["trained_now"])
        self.assertIn("--init data/runs/ship/pqn/slow-3-tuned/policy.bin", runs["slow-4-tuned"]["command"])
        log = read(os.path.join(self.root, "data/runs/ship/pqn/slow-4-tuned/log.txt"))
        self.assertIn(os.path.join(self.root, "data/runs/ship/pqn/slow-3-tuned/policy.bin"), log)
        runs = self.ship()
        self.assertFalse(runs["slow-3-tuned"]["trained_now"] or runs["slow-4-tuned"]["trained_now"])
        # Another first stage: another policy to start from, so the curriculum trains again.
        self.learner.runs[1].steps = 30000
        runs = self.ship()
        self.assertTrue(runs["slow-3-tuned"]["trained_now"] and runs["slow-4-tuned"]["trained_now"])

    def test_a_curriculum_from_a_run_it_does_not_have_is_refused(self):
        self.learner.runs[0].init = "slow-2-tuned"
        with self.assertRaises(SystemExit) as refused:
            self.ship()
        self.assertIn("starts from slow-2-tuned", str(refused.exception))


if __name__ == "__main__":
    unittest.main()
