"""What the tests share: small meshes and configs, independent readers and validators, batch
configs. ROOT is the repository (configs/, .ci/node), wherever a test file sits below tests/."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
