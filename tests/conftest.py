"""Process-wide set-up before any test module imports mujoco or renders, and the fixtures several suites share."""

import pytest

import v2f.sim  # noqa: F401  (chooses the headless GL backend, loads triton before any EGL display)


@pytest.fixture(autouse=True)
def no_mujoco_warnings():
    """Any MuJoCo warning (a NaN or huge QACC, a full contact buffer, ...) fails the test that produced it, instead of
    going to MUJOCO_LOG.TXT unseen."""
    import mujoco  # after v2f.sim, which picks the GL backend before mujoco loads

    raised: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(raised.append)
    yield
    mujoco.set_mju_user_warning(previous)
    assert not raised, f"MuJoCo warned: {raised}"


@pytest.fixture(scope="session")
def small_model():
    """(model, metadata): V2F (proposed) fitted on 300 lab fruits with its eps_y prior, the stand-in for the demo's."""
    from v2f.lab.dataset import make_dataset
    from v2f.model.proposed import V2FProposed

    model = V2FProposed(seed=0).fit(make_dataset(300, 0, progress=False))
    return model, {"eps_y_prior": model.eps_y_prior_}


@pytest.fixture(scope="session")
def small_model_dir(small_model, tmp_path_factory):
    """`small_model` saved as a model directory."""
    from v2f.model.artifacts import save_model

    directory = tmp_path_factory.mktemp("model") / "model"
    save_model(small_model[0], directory, small_model[1])
    return directory
