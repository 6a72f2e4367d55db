"""Void and incomplete bags (issue 19, items 1 and 2), written with the project's bag writer."""

from conftest import DT, step_response, write_run
import numpy as np

from nnref.analysis.cli import main, VOID_STATUS
from nnref.analysis.integrity import main as check

SECOND = ('second_publisher: more than one publisher on /clock (2), /joint_states (2): the '
          'first valid sample of a step is used')


def _diagnostics(node, message):
    """Inject a /diagnostics status of ``node`` at step 100 (as NnrefNode publishes it)."""
    def inject(writer, k, t_k, when):
        if k == 100 and when == 'after':
            sec, nanosec = divmod(int(round(t_k * 1e9)), 1_000_000_000)
            writer.write_object('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', {
                'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': ''},
                'status': [{'level': 2, 'name': node, 'message': message,
                            'hardware_id': 'nnref', 'values': []}]})
    return inject


def _bag(path, inject=None, steps=400):
    t = np.arange(steps) * DT
    write_run(path, t, step_response(t), y_desired=0.1 * np.sin(t), inject=inject)
    return path


def test_a_second_publisher_on_a_plant_topic_voids_the_run(capsys, tmp_path):
    """The table and the markdown say the run is void, analyze exits VOID_STATUS, one line."""
    clean = _bag(tmp_path / 'clean.mcap')
    void = _bag(tmp_path / 'void.mcap', _diagnostics(
        'controller', f'reference_lost: held; {SECOND}'))
    markdown = tmp_path / 'results.md'
    code = main([str(clean), str(void), '--label', 'a', '--label', 'b', '--markdown',
                 str(markdown)])
    out, err = capsys.readouterr()
    assert code == VOID_STATUS
    row = [line for line in out.splitlines() if line.startswith('run ')]
    assert len(row) == 1 and 'valid' in row[0] and 'VOID (a second publisher on /clock, ' \
        '/joint_states during the run (reported by controller)' in row[0], out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'analyze: {void}: the run is void: '), err
    table = markdown.read_text().splitlines()
    assert table[2].startswith('| run | valid | **VOID (a second publisher on /clock'), table
    assert main([str(clean)]) == 0
    assert 'VOID' not in capsys.readouterr().out


def test_a_second_publisher_elsewhere_does_not_void_it(capsys, tmp_path):
    """A second compensator (the reference topic, WARN) is reported by the nodes, not void."""
    bag = _bag(tmp_path / 'bag.mcap', _diagnostics(
        'controller', 'second_publisher: more than one publisher on '
        '/controller/reference_trajectory (2): the first valid sample of a step is used'))
    assert main([str(bag)]) == 0
    assert 'VOID' not in capsys.readouterr().out
    assert check([str(bag)]) == 0


def test_the_check_names_the_missing_steps_and_the_void(capsys, tmp_path):
    """A bag that lacks steps: one line per topic with its first missing steps, exit 1."""
    full = _bag(tmp_path / 'full.mcap')
    assert check([str(full), '/joint_states', '/ft_sensor/wrench', '--steps', '400']) == 0
    assert capsys.readouterr().out == ''
    short = _bag(tmp_path / 'short.mcap', steps=390)  # a run cut at step 390
    assert check([str(short), '/joint_states', '/ft_sensor/wrench', '/compensator/correction',
                  '--steps', '400', '--period', '0.005']) == 1
    assert capsys.readouterr().out.splitlines() == [
        f'{short}: /joint_states misses 10 of 400 steps (first: 390, 391, 392, 393, 394, ...)',
        f'{short}: /ft_sensor/wrench misses 10 of 400 steps (first: 390, 391, 392, 393, 394, '
        '...)',
        f'{short}: /compensator/correction misses 400 of 400 steps (first: 0, 1, 2, 3, 4, ...)']
    void = _bag(tmp_path / 'void.mcap', _diagnostics('trajectory', SECOND))
    assert check([str(void), '/joint_states', '--steps', '400']) == 1
    (line,) = capsys.readouterr().out.splitlines()
    assert line.startswith(f'{void}: void: a second publisher on /clock, /joint_states')
    assert check([str(tmp_path / 'none.mcap')]) == 1
    assert capsys.readouterr().out.strip() == f'{tmp_path / "none.mcap"}: no such file'
