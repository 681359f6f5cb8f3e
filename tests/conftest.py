"""Process-wide set-up before any test module imports mujoco or renders, and the fixtures several suites share."""

import pytest

import v2f.sim  # noqa: F401  (chooses the headless GL backend, loads triton before any EGL display)


@pytest.fixture(scope="session")
def small_model():
    """(model, metadata): a quick V2F fit on 300 lab fruits with its eps_y priors, the tests' stand-in for the demo's."""
    from v2f.lab.dataset import make_dataset
    from v2f.model.v2f_model import V2FModel

    frame = make_dataset(300, 0, progress=False)
    model = V2FModel(alpha=0.2, seed=0, n_members=2, epochs=400).fit(frame)
    by_group = frame.groupby(["date_type", "hydration_state"])["eps_y"].median()
    eps = frame[frame.hydration_state == "Normal"].groupby("date_type")["eps_y"].median()
    return model, {
        "eps_y_prior": {
            "by_group": {f"{c}/{h}": float(v) for (c, h), v in by_group.items()},
            "by_cultivar": {k: float(v) for k, v in eps.items()},
        }
    }


@pytest.fixture(scope="session")
def small_model_dir(small_model, tmp_path_factory):
    """`small_model` saved as a model directory."""
    from v2f.model.artifacts import save_model

    directory = tmp_path_factory.mktemp("model") / "model"
    save_model(small_model[0], directory, small_model[1])
    return directory
