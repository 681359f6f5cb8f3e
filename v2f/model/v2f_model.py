"""The three-stage physics-guided residual learner of the paper, with a seed ensemble for uncertainty.

Stage 1: gradient boosting estimates E (kPa) and nu from x (never from the target). Stage 2: the paper's Hertz stress
sigma_H from those estimates, times one effective scale kappa fitted by least squares on the training rows (the paper's
"learnable effective Hertzian contact model"; the ASAE modulus and R_eq = Y0 put the raw expression several times off
the measured stress, see docs/model.md). Stage 3: an MLP on standardised x predicts the residual r = sigma - sigma_H, trained
with L = (1 - alpha) L_data(r_hat, r) + alpha L_phys(sigma_hat, sigma_H), both mean squared errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from scipy import stats
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.ensemble import GradientBoostingRegressor
from sklearn.model_selection import KFold, cross_val_predict
from torch import nn

from v2f.errors import InputError
from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.model.domain import TrainingDomain
from v2f.model.eps_prior import eps_y_prior
from v2f.model.features import TARGET, feature_matrix
from v2f.model.threads import single_thread
from v2f.physics.hertz import paper_hertz_stress_pa

Z_90 = 1.6448536269514722  # two-sided 90 % normal quantile


def hertz_stress_kpa(e_kpa: np.ndarray, nu: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Stage 2 on feature rows: R_eq = Y0, delta = eps_y/100 Y0, area A0 (the expression is length-unit free)."""
    nu = np.clip(nu, 0.0, 0.499)
    return paper_hertz_stress_pa(np.clip(e_kpa, 1e-6, None), nu, x[:, 0], x[:, 8] / 100.0, x[:, 2])


class ResidualNet(nn.Module):
    def __init__(self, n_inputs: int, hidden: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        width = n_inputs
        for h in hidden:
            layers += [nn.Linear(width, h), nn.SiLU()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


@dataclass
class TrainingLog:
    epochs: int
    best_inner_loss: float
    inner_residual_rmse_kpa: float
    inner_relative_rmse: float  # RMS of (sigma_hat - sigma) / sigma on the inner split


class V2FModel(BaseEstimator, RegressorMixin):
    """sklearn-style estimator on the dataset frame (needs the feature columns; fit also needs E_kPa, nu, stress_y_kPa)."""

    def __init__(
        self,
        alpha: float = 0.2,
        hidden: tuple[int, ...] = (64, 64),
        epochs: int = 1500,
        learning_rate: float = 3e-3,
        weight_decay: float = 1e-4,
        patience: int = 100,
        inner_fraction: float = 0.15,
        n_members: int = 5,
        seed: int = 0,
        use_stage2: bool = True,
        learn_hertz_scale: bool = True,
    ):
        self.alpha = alpha
        self.hidden = hidden
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.patience = patience
        self.inner_fraction = inner_fraction
        self.n_members = n_members
        self.seed = seed
        self.use_stage2 = use_stage2
        self.learn_hertz_scale = learn_hertz_scale

    # --- stages 1 and 2 --------------------------------------------------------------------------------------------

    def _stage1_models(self) -> tuple[GradientBoostingRegressor, GradientBoostingRegressor]:
        def gbr(offset: int) -> GradientBoostingRegressor:
            return GradientBoostingRegressor(
                n_estimators=150, max_depth=3, learning_rate=0.05, subsample=0.8, random_state=self.seed + offset
            )

        return gbr(0), gbr(1)

    def _stage2(self, x: np.ndarray, e_kpa: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """The paper's sigma_H (kPa), before the effective scale."""
        return hertz_stress_kpa(e_kpa, nu, x) if self.use_stage2 else np.zeros(len(x))

    def stage1(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.modulus_model_.predict(x), self.poisson_model_.predict(x)

    # --- fitting ---------------------------------------------------------------------------------------------------

    def fit(self, frame: pd.DataFrame, y: object = None) -> V2FModel:
        with single_thread():
            return self._fit(frame)

    def _fit(self, frame: pd.DataFrame) -> V2FModel:
        if not 0.0 <= self.alpha <= 1.0:
            raise InputError(f"alpha must lie in [0, 1], got {self.alpha}")
        x = feature_matrix(frame, "training data")
        for column in ("E_kPa", "nu", TARGET):
            if column not in frame.columns:
                raise InputError(f"training data: missing column {column}")
        e_kpa, nu = frame["E_kPa"].to_numpy(float), frame["nu"].to_numpy(float)
        target = frame[TARGET].to_numpy(float)
        self.domain_, self.eps_y_prior_ = TrainingDomain.of(frame), eps_y_prior(frame)
        self.modulus_model_, self.poisson_model_ = self._stage1_models()
        # Out-of-fold Stage-1 estimates on the training rows, so Stage 3 learns from the errors it will meet in use.
        folds = KFold(5, shuffle=True, random_state=self.seed)
        e_oof = cross_val_predict(self._stage1_models()[0], x, e_kpa, cv=folds)
        nu_oof = cross_val_predict(self._stage1_models()[1], x, nu, cv=folds)
        self.modulus_model_.fit(x, e_kpa)
        self.poisson_model_.fit(x, nu)
        sigma_h = self._stage2(x, e_oof, nu_oof)
        fit_scale = self.learn_hertz_scale and self.use_stage2
        self.hertz_scale_ = float(np.dot(target, sigma_h) / np.dot(sigma_h, sigma_h)) if fit_scale else 1.0
        residual = target - self.hertz_scale_ * sigma_h
        self.x_mean_, self.x_scale_ = x.mean(axis=0), x.std(axis=0) + 1e-12
        self.residual_scale_ = float(residual.std()) + 1e-12
        self.members_: list[ResidualNet] = []
        self.logs_: list[TrainingLog] = []
        for member in range(self.n_members):
            net, log = self._train_member(x, residual, target, self.seed * 1000 + member)
            self.members_.append(net)
            self.logs_.append(log)
        # The error scales with the stress (a dried date's errors are kPa, a soaked one's tenths), so the aleatoric
        # part of the interval is relative.
        if self.members_:
            self.aleatoric_relative_ = float(np.sqrt(np.mean([log.inner_relative_rmse**2 for log in self.logs_])))
        else:  # Stage 2 alone: the Hertz term's own training error is the spread
            self.aleatoric_relative_ = float(np.sqrt(np.mean((residual / target) ** 2)))
        return self

    def _train_member(
        self, x: np.ndarray, residual: np.ndarray, target: np.ndarray, seed: int
    ) -> tuple[ResidualNet, TrainingLog]:
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(x))
        n_inner = max(1, round(self.inner_fraction * len(x)))
        inner, train = order[:n_inner], order[n_inner:]
        xs = torch.tensor((x - self.x_mean_) / self.x_scale_, dtype=torch.float32)
        rs = torch.tensor(residual / self.residual_scale_, dtype=torch.float32)
        net = ResidualNet(x.shape[1], tuple(self.hidden))
        optimiser = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
        best, best_state, best_epoch, since = np.inf, None, 0, 0
        for epoch in range(self.epochs):
            net.train()
            optimiser.zero_grad()
            loss = self._loss(net(xs[train]), rs[train])
            loss.backward()
            optimiser.step()
            net.eval()
            with torch.no_grad():
                inner_loss = float(self._loss(net(xs[inner]), rs[inner]))
            if inner_loss < best - 1e-7:
                best, best_epoch, since = inner_loss, epoch, 0
                best_state = {k: v.clone() for k, v in net.state_dict().items()}
            else:
                since += 1
                if since >= self.patience:
                    break
        net.load_state_dict(best_state)
        net.eval()
        with torch.no_grad():
            inner_error = (net(xs[inner]) - rs[inner]).numpy() * self.residual_scale_
        relative = inner_error / target[inner]
        return net, TrainingLog(
            best_epoch + 1, best, float(np.sqrt(np.mean(inner_error**2))), float(np.sqrt(np.mean(relative**2)))
        )

    def _loss(self, r_hat: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        # sigma_hat - sigma_H = r_hat, so L_phys is the mean square of the predicted residual.
        data = torch.mean((r_hat - r) ** 2)
        physics = torch.mean(r_hat**2)
        return (1.0 - self.alpha) * data + self.alpha * physics

    # --- prediction ------------------------------------------------------------------------------------------------

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """Residual predictions of every ensemble member, shape (members, rows), in kPa."""
        if not self.members_:
            return np.zeros((1, len(x)))
        xs = torch.tensor((x - self.x_mean_) / self.x_scale_, dtype=torch.float32)
        with torch.no_grad(), single_thread():
            return np.stack([net(xs).numpy().astype(float) for net in self.members_]) * self.residual_scale_

    def predict_details(
        self,
        frame: pd.DataFrame,
        source: str = "data",
        eps_y_from_prior: bool = False,
        lower_percentile: float = LOWER_BOUND_PERCENTILE,
    ) -> pd.DataFrame:
        """Every intermediate: E, nu, sigma_H (raw and scaled), r_hat, sigma_hat, its 90 % interval and its normal
        one-sided lower bound at `lower_percentile`, in kPa.

        As published, the interval is the ensemble's spread and the training error's: it is the same whether eps_y
        was measured or taken from the prior (`eps_y_from_prior` is accepted for the common contract and changes
        nothing), which is why it covers fewer fruits in the controller than in `v2f cv`."""
        x = feature_matrix(frame, source)
        e_kpa, nu = self.stage1(x)
        sigma_h_raw = self._stage2(x, e_kpa, nu)
        sigma_h = self.hertz_scale_ * sigma_h_raw
        members = self.residuals(x)
        r_hat = members.mean(axis=0)
        sigma_hat = sigma_h + r_hat
        spread = np.sqrt(members.var(axis=0) + (self.aleatoric_relative_ * np.abs(sigma_hat)) ** 2)
        return pd.DataFrame(
            {
                "E_kPa": e_kpa,
                "nu": nu,
                "sigma_H_raw_kPa": sigma_h_raw,
                "hertz_scale": self.hertz_scale_,
                "sigma_H_kPa": sigma_h,
                "r_hat_kPa": r_hat,
                "sigma_hat_kPa": sigma_hat,
                "sigma_std_kPa": spread,
                "sigma_lower_kPa": sigma_hat - Z_90 * spread,
                "sigma_upper_kPa": sigma_hat + Z_90 * spread,
                "sigma_lower_bound_kPa": sigma_hat + stats.norm.ppf(lower_percentile / 100.0) * spread,
            }
        )

    def predict(self, frame: pd.DataFrame) -> np.ndarray:
        return self.predict_details(frame)["sigma_hat_kPa"].to_numpy()
