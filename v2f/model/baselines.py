"""The paper's twelve baselines, each a pipeline whose scaling is fitted inside the fold."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.dummy import DummyRegressor
from sklearn.ensemble import ExtraTreesRegressor, GradientBoostingRegressor, RandomForestRegressor
from sklearn.linear_model import ElasticNet, Lasso, LinearRegression, Ridge
from sklearn.neighbors import KNeighborsRegressor
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVR

from v2f.model.features import TARGET, feature_matrix


class FrameRegressor(BaseEstimator, RegressorMixin):
    """Adapts a pipeline on x to the dataset frame, so baselines and V2F share one evaluation loop."""

    def __init__(self, pipeline: Pipeline):
        self.pipeline = pipeline

    def fit(self, frame, y=None):
        self.pipeline.fit(feature_matrix(frame), frame[TARGET].to_numpy(float))
        return self

    def predict(self, frame) -> np.ndarray:
        return self.pipeline.predict(feature_matrix(frame))


def _scaled(model) -> Callable[[int], FrameRegressor]:
    return lambda seed: FrameRegressor(make_pipeline(StandardScaler(), model(seed)))


BASELINES: dict[str, Callable[[int], FrameRegressor]] = {
    "Mean": _scaled(lambda s: DummyRegressor(strategy="mean")),
    "Median": _scaled(lambda s: DummyRegressor(strategy="median")),
    "Linear Regression": _scaled(lambda s: LinearRegression()),
    "Ridge": _scaled(lambda s: Ridge(alpha=1.0)),
    "Lasso": _scaled(lambda s: Lasso(alpha=1.0, random_state=s)),
    "ElasticNet": _scaled(lambda s: ElasticNet(alpha=0.1, l1_ratio=0.5, random_state=s)),
    "Random Forest": _scaled(lambda s: RandomForestRegressor(n_estimators=200, random_state=s, n_jobs=1)),
    "Gradient Boosting": _scaled(lambda s: GradientBoostingRegressor(random_state=s)),
    "Extra Trees": _scaled(lambda s: ExtraTreesRegressor(n_estimators=200, random_state=s, n_jobs=1)),
    "SVR (RBF)": _scaled(lambda s: SVR(kernel="rbf")),
    "SVR (Linear)": _scaled(lambda s: SVR(kernel="linear")),
    "KNN": _scaled(lambda s: KNeighborsRegressor(n_neighbors=5)),
}


class LogLinear(BaseEstimator, RegressorMixin):
    """Least squares of log stress on [log Y0, log Z0, log A0, log eps_y, one-hot cultivar and hydration]: the
    multiplicative structure of Hertz with free exponents and nothing else (issue 13's five-line reference)."""

    def fit(self, frame, y=None):
        self.model_ = LinearRegression().fit(self._x(frame), np.log(frame[TARGET].to_numpy(float)))
        return self

    @staticmethod
    def _x(frame) -> np.ndarray:
        x = feature_matrix(frame)
        return np.column_stack([np.log(x[:, [0, 1, 2, 8]]), x[:, 4:8]])

    def predict(self, frame) -> np.ndarray:
        return np.exp(self.model_.predict(self._x(frame)))


BASELINES["Log-linear (least squares)"] = lambda seed: LogLinear()
