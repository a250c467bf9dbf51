"""codesign: nested plant/controller co-design over FMUs.

The Python API (docs/python_api.md)::

    import codesign
    scenario = codesign.load_scenario("scenarios/quick.toml")
    episode = codesign.run_episode(scenario, theta_sp=12.0)
    run = codesign.run_study(scenario, out="runs/quick", workers=2)
    run = codesign.open_run("runs/quick")

The names are loaded on first use, so that ``import codesign`` stays cheap
(no numpy, no FMU library).
"""

__version__ = "0.1.0"

#: exported name -> the module that defines it
_EXPORTS = {
    "load_scenario": "api", "run_episode": "api", "run_study": "api", "resume_study": "api", "open_run": "api",
    "Episode": "api", "Run": "api", "ask_tell": "api", "AskTellStudy": "asktell", "AskedBatch": "asktell",
    "Told": "asktell", "TellError": "asktell",
    "CodesignError": "errors", "ScenarioError": "errors", "FMUError": "errors", "SimulationError": "errors",
    "ToolchainError": "errors", "StoreError": "store", "StudyError": "study", "RunDirError": "rundir",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'codesign' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"codesign.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *__all__})
