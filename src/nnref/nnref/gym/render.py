"""The picture of an episode: the arm at the wall, and the force trace (matplotlib Agg)."""

import numpy as np

WALL_SPAN = (-0.25, 0.35)
"""y range [m] of the wall that is drawn."""


def draw(figure, loop, rows, steps):
    """Draw the current state of ``loop`` and the force of ``rows`` on ``figure``; return RGB.

    figure: a ``matplotlib.figure.Figure`` (reused between frames); rows: the recorded steps
    (``SealedCellEnv.rows``: t first, the noise-free contact force x last but one); steps: the
    episode's length (the time axis).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = figure.canvas if isinstance(figure.canvas, FigureCanvasAgg) else \
        FigureCanvasAgg(figure)
    figure.clear()
    arm_ax, force_ax = figure.subplots(1, 2, gridspec_kw={'width_ratios': (1, 1.4)})
    plant = loop.plant
    q1, q2 = plant.state[:2]
    l1, _ = plant.config.arm.link_lengths
    x, y = plant.arm.kinematics(q1, q2)[:2]
    elbow = (l1 * np.cos(q1), l1 * np.sin(q1))
    wall_y = np.linspace(*WALL_SPAN, 50)
    wall_x = [plant.wall.surface(v)[0] for v in wall_y]
    arm_ax.fill_betweenx(wall_y, wall_x, max(wall_x) + 0.05, color='0.85')
    arm_ax.plot(wall_x, wall_y, color='0.3', lw=2)
    arm_ax.plot([0.0, elbow[0], x], [0.0, elbow[1], y], '-o', color='tab:blue', lw=4, ms=6)
    reference = loop.published
    if reference is not None:
        arm_ax.plot(reference.x, reference.y, 'x', color='tab:red', ms=8, label='reference')
        arm_ax.legend(loc='lower left', fontsize=7)
    arm_ax.set(xlim=(-0.05, 0.65), ylim=WALL_SPAN, aspect='equal',
               title=f't = {plant.time:.3f} s', xlabel='x [m]', ylabel='y [m]')
    period = plant.config.period
    if rows:
        a = np.array([(r[0], r[-2], r[-10]) for r in rows])
        force_ax.plot(a[:, 0], a[:, 1], color='tab:blue', label='contact force')
        force_ax.plot(a[:, 0], a[:, 2], '--', color='tab:orange', label='F_d')
        force_ax.legend(loc='lower right', fontsize=7)
    force_ax.set(xlim=(0.0, steps * period), ylim=(0.0, 50.0), xlabel='t [s]',
                 ylabel='F_x [N]', title='force')
    figure.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
