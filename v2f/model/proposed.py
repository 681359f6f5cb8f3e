"""V2F (proposed): the three stages in log space, chosen and calibrated on groups the fit never saw.

Stage 1: log E (kPa) and nu by ridge regression on [log Y0, log Z0, log A0, log eps_y], additive one-hot cultivar and
hydration effects and their interactions (penalised harder, so a (cultivar, hydration) pair never seen in training
gets the sum of its levels' effects). Stage 2: the effective Hertz law in log space,
log sigma = c + w . [log E*, log Y0, log eps_y, log A0, log Z0] + group effects, with w shrunk towards the paper's
exponents (1, 2, 1.5, -1, 0) (sigma_H = 4/3 E* sqrt(Y0) (eps_y Y0)^1.5 / A0), fitted under Huber's loss (heavy-tailed
labs, gross outliers). Stage 3: an MLP on the standardised log inputs only predicts the log residual: the group
effects stay additive in Stage 2, so the network cannot learn an offset for one (cultivar, hydration) pair that no
unseen pair shares. It is trained with alpha = 0 and scaled by (1 - alpha): for a network whose last layer is linear
that is the minimiser of the paper's L = (1 - alpha) MSE(r_hat, r) + alpha MSE(r_hat, 0) (the physics term, in log
space, is the mean square of the residual). Capacity, alpha and the Stage-2 penalty are chosen on inner group-held-out
predictions (GroupKFold inside the training groups); alpha = 1 (Stage 2 alone) is a candidate, and Stage 3 is kept
only when it beats Stage 2 by more than one standard error over the held-out groups. The chosen model's
leave-one-group-out residuals (fits on all training groups but one, the nearest to the final fit on all of them)
calibrate the conformal intervals (`v2f.model.conformal`).

Two calibrations: one on the held-out rows as measured, for a fruit whose eps_y was measured, and one on the same rows
with eps_y replaced by the group's prior (`v2f.model.eps_prior`), for a fruit whose eps_y nobody measured (the
controller's case: a camera sees sizes, not the strain at bioyield). Within a group log eps_y spreads by 0.3-0.4 and
the stress follows it with slope 1.25, so the prior's bounds must be wider by that spread or the weakest fruits of a
group get a lower bound above their truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.model_selection import GroupKFold, LeaveOneGroupOut

from v2f import exact
from v2f.errors import InputError
from v2f.model.conformal import LOWER_BOUND_PERCENTILE, LogConformal
from v2f.model.domain import TrainingDomain
from v2f.model.eps_prior import eps_y_prior, with_prior_eps_y
from v2f.model.features import TARGET, groups_of
from v2f.model.in_hand import InHandBound
from v2f.model.logspace import huber_ridge, level_codes, log_inputs, ridge
from v2f.model.threads import single_thread
from v2f.model.v2f_model import ResidualNet

HERTZ_EXPONENTS = np.array([1.0, 2.0, 1.5, -1.0, 0.0])  # on log E*, log Y0, log eps_y, log A0, log Z0
LOG_HERTZ_CONSTANT = float(np.log(4.0 / 3.0 / 100.0**1.5))  # eps_y in percent


@dataclass
class LinearStage:
    """A fitted ridge: intercept and weights (plain numbers, so artifacts store them as JSON)."""

    intercept: float
    weights: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.intercept + exact.row_dot(x, self.weights)


@dataclass
class Design:
    """Every input block of one frame."""

    logs: np.ndarray  # standardised log inputs
    main: np.ndarray
    inter: np.ndarray

    @property
    def stage1(self) -> np.ndarray:
        return np.hstack([self.logs, self.main, self.inter])


class V2FProposed(BaseEstimator, RegressorMixin):
    """sklearn-style estimator on the dataset frame (fit also needs E_kPa, nu and stress_y_kPa)."""

    def __init__(
        self,
        capacities: tuple[tuple[int, ...], ...] = ((16,),),
        stage2_penalties: tuple[float, ...] = (1e-4,),
        interaction_penalties: tuple[float, ...] = (1e6,),
        main_penalty: float = 0.3,
        inner_folds: int = 4,
        epochs: int = 200,
        learning_rate: float = 1e-2,
        weight_decay: float = 1e-3,
        seed: int = 0,
        robust: bool = True,
    ):
        self.capacities = capacities
        self.stage2_penalties = stage2_penalties
        self.interaction_penalties = interaction_penalties
        self.main_penalty = main_penalty
        self.inner_folds = inner_folds
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.seed = seed
        self.robust = robust

    # --- design ----------------------------------------------------------------------------------------------------

    def _design(self, frame: pd.DataFrame, source: str) -> Design:
        main, inter = level_codes(frame)
        return Design((log_inputs(frame, source) - self.log_mean_) / self.log_scale_, main, inter)

    def _stage1_penalty(self, n_logs: int, interaction_penalty: float) -> np.ndarray:
        return np.concatenate([np.full(n_logs, 1e-3), np.full(6, self.main_penalty), np.full(9, interaction_penalty)])

    # --- the stages as pure steps on a design ----------------------------------------------------------------------

    def _fit_linear(self, d: Design, log_e: np.ndarray, nu: np.ndarray, log_y: np.ndarray, penalties: tuple):
        """Stages 1 and 2 for (Stage-2 exponent penalty, interaction penalty)."""
        stage2_penalty, interaction_penalty = penalties
        penalty = self._stage1_penalty(d.logs.shape[1], interaction_penalty)
        modulus = LinearStage(*ridge(d.stage1, log_e, penalty))
        poisson = LinearStage(*ridge(d.stage1, nu, penalty))
        z = self._stage2_inputs(d, modulus, poisson)
        prior = np.concatenate([HERTZ_EXPONENTS, np.zeros(d.main.shape[1] + d.inter.shape[1])])
        penalty2 = np.concatenate([np.full(5, stage2_penalty), penalty[-15:]])
        hertz = LinearStage(*(huber_ridge if self.robust else ridge)(z, log_y - LOG_HERTZ_CONSTANT, penalty2, prior))
        return modulus, poisson, hertz

    def _stage2_inputs(self, d: Design, modulus: LinearStage, poisson: LinearStage) -> np.ndarray:
        logs = d.logs * self.log_scale_ + self.log_mean_  # back to raw logs: the exponents are physical
        log_e_star = _log_effective_modulus(modulus(d.stage1), poisson(d.stage1))
        return np.column_stack([log_e_star, logs[:, 0], logs[:, 3], logs[:, 2], logs[:, 1], d.main, d.inter])

    def _stage2_log(self, d: Design, modulus: LinearStage, poisson: LinearStage, hertz: LinearStage) -> np.ndarray:
        """Log Stage-2 stress (log kPa) of these linear stages on a design."""
        return hertz(self._stage2_inputs(d, modulus, poisson)) + LOG_HERTZ_CONSTANT

    def _train_mlp(self, x: np.ndarray, residual: np.ndarray, hidden: tuple[int, ...], seed: int) -> ResidualNet:
        torch.manual_seed(seed)
        net = ResidualNet(x.shape[1], hidden)
        xs, rs = torch.tensor(x, dtype=torch.float32), torch.tensor(residual, dtype=torch.float32)
        optimiser = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
        for _ in range(self.epochs):
            optimiser.zero_grad()
            loss = torch.mean((net(xs) - rs) ** 2)
            loss.backward()
            optimiser.step()
        net.eval()
        return net

    @staticmethod
    def _mlp_predict(net: ResidualNet, x: np.ndarray) -> np.ndarray:
        # In float64 with a fixed summation order: torch's kernels differ in the last bits from CPU to CPU.
        return exact.mlp_forward(exact.torch_layers(net.net), x)[:, 0]

    # --- fitting ---------------------------------------------------------------------------------------------------

    def fit(self, frame: pd.DataFrame, y: object = None) -> V2FProposed:
        with single_thread():
            return self._fit(frame)

    def _fit(self, frame: pd.DataFrame) -> V2FProposed:
        for column in ("E_kPa", "nu", TARGET):
            if column not in frame.columns:
                raise InputError(f"training data: missing column {column}")
        logs = log_inputs(frame, "training data")
        self.domain_, self.eps_y_prior_ = TrainingDomain.of(frame), eps_y_prior(frame)
        self.log_mean_, self.log_scale_ = logs.mean(axis=0), logs.std(axis=0) + 1e-12
        d = self._design(frame, "training data")
        log_e, nu = np.log(frame["E_kPa"].to_numpy(float)), frame["nu"].to_numpy(float)
        log_y = np.log(frame[TARGET].to_numpy(float))
        groups = groups_of(frame)
        self.selection_ = self._select(d, log_e, nu, log_y, groups)
        best = self.selection_["chosen"]
        self.penalties_ = tuple(best["penalties"])
        self.hidden_ = tuple(best["hidden"])
        self.alpha_ = best["alpha"]
        self.modulus_, self.poisson_, self.hertz_, self.residual_net_ = self._fit_chosen(d, log_e, nu, log_y)
        dp = self._design(with_prior_eps_y(frame, self.eps_y_prior_), "training data")
        oof, oof_prior, oof_stiffness, seen = self._calibration_predictions(d, dp, log_e, nu, log_y, groups)
        self.conformal_ = LogConformal.fit((log_y - oof)[seen], groups[seen])
        self.conformal_prior_eps_ = LogConformal.fit((log_y - oof_prior)[seen], groups[seen])
        self.stiffness_errors_ = (_log_effective_modulus(log_e, nu) - oof_stiffness)[seen]
        self.in_hand_ = InHandBound.fit(self.conformal_prior_eps_.residuals, self.stiffness_errors_, groups[seen])
        self._fit_stiffness_link(dp, log_e, nu, log_y)
        return self

    def _fit_stiffness_link(self, dp: Design, log_e, nu, log_y) -> None:
        """What an in-hand stiffness measurement can tell about F_y given what the camera saw (`v2f.control.refine`):
        on the training rows predicted as the controller predicts (eps_y from the prior), the root mean square of
        Stage 1's log E* error (measured less predicted) and the slope of the log residual on it. In-sample, because
        the controller refines only fruits of groups the model was trained on (it refuses the others)."""
        error = _log_effective_modulus(log_e, nu) - _log_effective_modulus(
            self.modulus_(dp.stage1), self.poisson_(dp.stage1)
        )
        residual = log_y - self._predict_with(dp, self._stages)[1]
        self.stiffness_log_sd_ = float(np.sqrt(np.mean(error**2)))  # about a zero mean
        self.stiffness_slope_ = float(np.polyfit(error, residual, 1)[0])

    def _fit_chosen(self, d: Design, log_e, nu, log_y) -> tuple:
        """The chosen stages on these rows: (modulus, poisson, hertz, residual net or None)."""
        modulus, poisson, hertz = self._fit_linear(d, log_e, nu, log_y, self.penalties_)
        if self.alpha_ >= 1.0:
            return modulus, poisson, hertz, None
        stage2 = self._stage2_log(d, modulus, poisson, hertz)
        return modulus, poisson, hertz, self._train_mlp(d.logs, log_y - stage2, self.hidden_, self.seed)

    def _predict_with(self, d: Design, stages: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(log Stage-2 stress, log sigma_hat) of `stages` (as `_fit_chosen` returns them) on a design."""
        modulus, poisson, hertz, net = stages
        stage2 = self._stage2_log(d, modulus, poisson, hertz)
        return stage2, stage2 if net is None else stage2 + (1.0 - self.alpha_) * self._mlp_predict(net, d.logs)

    @property
    def _stages(self) -> tuple:
        """The fitted stages, as `_fit_chosen` returns them."""
        return self.modulus_, self.poisson_, self.hertz_, self.residual_net_

    def _calibration_predictions(
        self, d: Design, dp: Design, log_e, nu, log_y, groups
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Leave-one-group-out predictions of the chosen model, as measured and with eps_y from the prior (design
        `dp`), Stage 1's log E* with eps_y from the prior, and the rows that calibrate (their cultivar and hydration
        levels seen in the split's training rows).

        The final model is trained on all G groups; its errors on a new group are those of a fit on G - 1 groups,
        not those of the selection's inner folds (3/4 of the groups: level effects from fewer groups, and splits
        whose training groups fall apart into two sets no level joins, so the effects between them are not
        identified). Calibrated on those, the intervals over-covered (skin lab 0.957, docs/model.md).
        """
        oof, oof_prior, oof_stiffness = np.zeros(len(log_y)), np.zeros(len(log_y)), np.zeros(len(log_y))
        seen = np.zeros(len(log_y), bool)
        for train, val in LeaveOneGroupOut().split(d.logs, groups=groups):
            seen[val] = (d.main[val] <= d.main[train].max(axis=0)).all(axis=1)
            stages = self._fit_chosen(_rows(d, train), log_e[train], nu[train], log_y[train])
            held_out = _rows(dp, val)
            oof[val] = self._predict_with(_rows(d, val), stages)[1]
            oof_prior[val] = self._predict_with(held_out, stages)[1]
            oof_stiffness[val] = _log_effective_modulus(stages[0](held_out.stage1), stages[1](held_out.stage1))
        if len(set(groups[seen])) < 2:  # few groups: calibrate on every held-out row
            seen[:] = True
        return oof, oof_prior, oof_stiffness, seen

    def _select(self, d: Design, log_e, nu, log_y, groups) -> dict:
        """Inner group folds: the linear stages' penalties first (cheap), then Stage 3's capacity and alpha.

        Returns the candidates with their out-of-group mean square log error and the chosen one. Scores use only
        the held-out rows whose cultivar and hydration levels the split's training rows hold: a fruit of an unseen
        level is refused in use (`v2f.model.domain`), so its error would only mislead the choice.
        """
        n_groups = len(set(groups))
        if n_groups < 2:
            raise InputError("training data: needs at least 2 (date_type, hydration_state) groups")
        splits = list(GroupKFold(min(self.inner_folds, n_groups)).split(d.logs, groups=groups))
        grid = [(p, q) for p in self.stage2_penalties for q in self.interaction_penalties]
        stage2 = {g: np.zeros(len(log_y)) for g in grid}
        fitted = {g: [] for g in grid}  # per split: Stage 2 on its own training rows
        seen = np.zeros(len(log_y), bool)
        for train, val in splits:
            seen[val] = (d.main[val] <= d.main[train].max(axis=0)).all(axis=1)
            dt, dv = _rows(d, train), _rows(d, val)
            for g in grid:
                modulus, poisson, hertz = self._fit_linear(dt, log_e[train], nu[train], log_y[train], g)
                stage2[g][val] = self._stage2_log(dv, modulus, poisson, hertz)
                fitted[g].append(self._stage2_log(dt, modulus, poisson, hertz))
        if len(set(groups[seen])) < 2:  # few groups (a 6-group lab): score on every held-out row
            seen[:] = True
        mse = {g: float(np.mean((log_y - stage2[g])[seen] ** 2)) for g in grid}
        linear = min(mse, key=mse.get)
        residual = log_y - stage2[linear]
        candidates = [{"penalties": list(g), "hidden": [], "alpha": 1.0, "mse": m} for g, m in mse.items()]
        best_oof, chosen = stage2[linear], candidates[grid.index(linear)]
        for hidden in self.capacities:
            g = np.zeros(len(log_y))
            for (train, val), s2 in zip(splits, fitted[linear], strict=True):
                net = self._train_mlp(d.logs[train], log_y[train] - s2, hidden, self.seed)
                g[val] = self._mlp_predict(net, d.logs[val])
            r, h = residual[seen], g[seen]
            scale = float(np.clip(np.dot(r, h) / max(float(np.dot(h, h)), 1e-12), 0.0, 1.0))  # 1 - alpha
            candidate = {
                "penalties": list(linear),
                "hidden": list(hidden),
                "alpha": 1.0 - scale,
                "mse": float(np.mean((r - scale * h) ** 2)),
            }
            candidates.append(candidate)
            if _clearly_better((log_y - best_oof)[seen], r - scale * h, groups[seen]):
                best_oof, chosen = stage2[linear] + scale * g, candidate
        return {"candidates": candidates, "chosen": chosen, "inner_folds": len(splits)}

    # --- prediction ------------------------------------------------------------------------------------------------

    def predict_log(self, frame: pd.DataFrame, source: str = "data") -> tuple[np.ndarray, np.ndarray, Design]:
        """(log Stage-2 stress, log sigma_hat) in log kPa, and the design."""
        d = self._design(frame, source)
        stage2, log_hat = self._predict_with(d, self._stages)
        return stage2, log_hat, d

    def predict_details(
        self,
        frame: pd.DataFrame,
        source: str = "data",
        eps_y_from_prior: bool = False,
        lower_percentile: float = LOWER_BOUND_PERCENTILE,
    ) -> pd.DataFrame:
        """Every intermediate in kPa: E, nu, sigma_H (raw Hertz and effective), r_hat, sigma_hat, its two-sided 90 %
        interval and its one-sided lower bound at `lower_percentile`; the bounds calibrated for an eps_y taken from the
        prior when `eps_y_from_prior`, else for a measured one."""
        stage2, log_hat, d = self.predict_log(frame, source)
        conformal = self.conformal_prior_eps_ if eps_y_from_prior else self.conformal_
        e_kpa, nu = exact.exp(self.modulus_(d.stage1)), np.clip(self.poisson_(d.stage1), 0.0, 0.499)
        logs = d.logs * self.log_scale_ + self.log_mean_
        raw = exact.exp(
            _log_effective_modulus(exact.log(e_kpa), nu)
            + 2.0 * logs[:, 0]
            + 1.5 * logs[:, 3]
            - logs[:, 2]
            + LOG_HERTZ_CONSTANT
        )
        sigma_h, sigma_hat = exact.exp(stage2), exact.exp(log_hat)
        lower, upper = conformal.interval(log_hat)
        return pd.DataFrame(
            {
                "E_kPa": e_kpa,
                "nu": nu,
                "sigma_H_raw_kPa": raw,
                "hertz_scale": sigma_h / raw,
                "sigma_H_kPa": sigma_h,
                "r_hat_kPa": sigma_hat - sigma_h,
                "sigma_hat_kPa": sigma_hat,
                "sigma_lower_kPa": lower,
                "sigma_upper_kPa": upper,
                "sigma_lower_bound_kPa": conformal.lower_bound(log_hat, lower_percentile),
            }
        )

    def predict(self, frame: pd.DataFrame) -> np.ndarray:
        return exact.exp(self.predict_log(frame)[1])


def _log_effective_modulus(log_e: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """log E* = log E - log(1 - nu^2), nu clipped to [0, 0.499] as Stage 1 predicts it."""
    return log_e - exact.log1p(-(np.clip(nu, 0.0, 0.499) ** 2))


def _rows(d: Design, index: np.ndarray) -> Design:
    return Design(d.logs[index], d.main[index], d.inter[index])


def _clearly_better(incumbent: np.ndarray, challenger: np.ndarray, groups: np.ndarray) -> bool:
    """The one-standard-error rule over held-out groups: the challenger's out-of-group residuals must cut the mean
    square error per group by more than one standard error of that cut, so a gain carried by one or two groups
    (selection noise with 7-8 training groups) keeps the simpler model."""
    cut = np.array([np.mean(incumbent[groups == g] ** 2 - challenger[groups == g] ** 2) for g in np.unique(groups)])
    return float(cut.mean()) > float(cut.std(ddof=1)) / np.sqrt(len(cut))
