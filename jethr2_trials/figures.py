"""Figures of takeoff trials, drawn from bags (analysis.load_trial): the paper's Fig. 9
(attitude after liftoff, one panel per condition and angle) and Fig. 10 (foot pitch)."""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from jethr2_trials.analysis import ANGLES, attitude_after_liftoff, liftoff_and_takeoff


def attitude_figure(path, trials_by_condition, angles=('pitch', 'yaw')):
    """Rows: angles; columns: conditions; one line per trial (repetition)."""
    columns = list(trials_by_condition)
    figure, axes = plt.subplots(len(angles), len(columns), squeeze=False,
                                figsize=(4.5 * len(columns), 2.8 * len(angles)), sharex=True)
    for column, condition in enumerate(columns):
        for label, trial in trials_by_condition[condition]:
            takeoff_t, lift_t = liftoff_and_takeoff(trial)
            if lift_t is None:
                continue
            t, degrees = attitude_after_liftoff(trial, takeoff_t, lift_t)
            for row, angle in enumerate(angles):
                axes[row][column].plot(t, degrees[ANGLES.index(angle)], label=label)
        for row, angle in enumerate(angles):
            ax = axes[row][column]
            ax.set_title(f'{condition}: {angle}', fontsize=10)
            ax.set_ylabel(f'{angle} [deg]')
            ax.grid(alpha=0.3)
        axes[-1][column].set_xlabel('time after liftoff [s]')
        axes[0][column].legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def feet_figure(path, trials, title='foot pitch'):
    """Left, right and mean commanded foot pitch (base_link) after liftoff, per trial."""
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharex=True)
    for label, trial in trials:
        _, lift_t = liftoff_and_takeoff(trial)
        feet = trial.foot_pitch
        if lift_t is None or not len(feet.t):
            continue
        after = feet.t >= lift_t
        t = feet.t[after] - lift_t
        left, right = np.degrees(feet.values[after, 0]), np.degrees(feet.values[after, 1])
        line, = axes[0].plot(t, left, label=f'{label} left')
        axes[0].plot(t, right, '--', color=line.get_color(), label=f'{label} right')
        axes[1].plot(t, (left + right) / 2, color=line.get_color(), label=label)
    axes[0].set_title(f'{title}: left (solid) and right (dashed)', fontsize=10)
    axes[1].set_title(f'{title}: mean of both feet', fontsize=10)
    for ax in axes:
        ax.set_xlabel('time after liftoff [s]')
        ax.set_ylabel('foot pitch [deg]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
