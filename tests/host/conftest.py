import sys
from pathlib import Path

# test fixtures of this folder (plant_fixture, fake_drive) import as plain modules
sys.path.insert(0, str(Path(__file__).resolve().parent))
