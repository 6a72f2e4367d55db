"""Smoke test of the benchmark code: tiny sizes, well-formed output, no timing assertions."""

import json
import os

import numpy as np
import pytest

from nnref.bench import core_bench, machine, messaging_floor, process_bench, report
from nnref.nodes.graph.in_process import run_graph


def test_core_bench_and_report_print_a_bench_line(tmp_path, capsys):
    """core_bench runs with tiny sizes; the report of a partial run ends with a BENCH line."""
    assert core_bench.main(['--duration', '0.05', '--repeats', '1', '--plant-steps', '3',
                            '--no-compile', '--output', str(tmp_path / 'core.json')]) == 0
    data = json.loads((tmp_path / 'core.json').read_text())
    assert data['core_us']['median'] > 0.0 and data['nn_us']['n'] == 1
    assert data['core_fused_equals_python'] and data['core_uncompensated_fused_equals_python']
    assert data['nn_compiled_equals_python'] and data['plant_compiled_equals_python']
    (tmp_path / 'multiproc.json').write_text(json.dumps({'steps': 10, 'seconds': 0.01,
                                                         'us_per_step': 1000.0, 'rtf': 5.0}))
    (tmp_path / 'memory.txt').write_text('lockstep plant 70000\n')
    capsys.readouterr()
    assert report.main([str(tmp_path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert report.BENCH_LINE.match(lines[-1]), lines[-1]
    assert 'multiproc_rtf=5.000' in lines[-1] and 'rt_missed=-1' in lines[-1]
    assert any('plant [lockstep]' in line for line in lines)


def test_process_parsers(tmp_path):
    """Plant log span, probe periods, burst and diagnostics evaluation on synthetic input."""
    log = ['[INFO] [100.000000000] [plant]: starting: 3 steps in lockstep',
           '[INFO] [100.500000000] [plant]: sim time 0.01 s',
           '[INFO] [101.000000000] [plant]: finished 200 steps (t = 1.000 s)']
    assert process_bench.plant_span(log) == (200, 1.0)
    stats = process_bench.period_stats([0, 5_000_000, 10_000_000, 17_000_000], 0.005)
    assert stats['period_max_ms'] == 7.0 and stats['late_over_1ms'] == 1
    probe = tmp_path / 'probe.txt'
    probe.write_text('1 0\n2 5000000\n')
    assert process_bench.read_probe(probe) == ([1, 2], [0, 5000000])


FULL_LINE = ('BENCH core_us=8.1 core_python_us=300.0 core_ratio=37.0 '
             'core_uncompensated_us=5.2 nn_us=1.0 inproc_us=950.0 ratio=117.3 '
             'multiproc_rtf=2.5 rt_missed=0 rt_p99_ms=0.4')


def test_bench_line_pattern():
    """The documented BENCH line format is what the report writes."""
    assert report.BENCH_LINE.match(FULL_LINE)
    line = report.bench_line({'core_us': 1.0, 'core_python_us': 40.0, 'core_ratio': 40.0,
                              'core_uncompensated_us': 0.5, 'nn_us': 2.0, 'inproc_us': 3.0,
                              'ratio': 3.0, 'multiproc_rtf': 4.0, 'rt_missed': 0,
                              'rt_p99_ms': 0.5})
    assert line == ('BENCH core_us=1.000 core_python_us=40.000 core_ratio=40.000 '
                    'core_uncompensated_us=0.500 nn_us=2.000 inproc_us=3.000 ratio=3.000 '
                    'multiproc_rtf=4.000 rt_missed=0 rt_p99_ms=0.500')


def test_messaging_floor_runs_its_steps():
    """The no-op graph of the messaging floor completes its lockstep steps."""
    assert messaging_floor.run_floor(20, timeout=30.0) > 0.0


def test_graph_without_probe_still_runs_every_step():
    """record=False times the nodes alone: no series, but every step commanded."""
    run = run_graph('compensated', 0.05, record=False, timeout=30.0)
    assert run.result is None and run.steps == 10
    assert run.counters['controller']['commands'] == 10
    assert run.counters['compensator']['references'] == 10


def test_machine_floor_statistics(tmp_path):
    """Lateness statistics and the steal field of /proc/stat, on synthetic input."""
    stats = machine.floor_stats(np.array([0.0001, 0.002, 0.006]), 0.005)
    assert stats['late_over_1ms'] == 2 and stats['late_over_period'] == 1
    assert stats['late_max_ms'] == 6.0
    stat = tmp_path / 'stat'
    stat.write_text('cpu  1 2 3 4 5 6 7 300 0 0\ncpu0 1 2 3 4 5 6 7 150 0 0\n')
    assert machine.steal_seconds(str(stat)) == 300 / os.sysconf('SC_CLK_TCK')
    assert len(machine.run_floor(0.02, 200.0)) == 4


def test_two_host_figures_in_the_report(tmp_path, capsys):
    """The logged reference timing is parsed; the report shows the two hosts, or why not."""
    line = ('[INFO] [100.0] [controller]: reference timing: reference_latency_p50_ms=1.250 '
            'reference_latency_p99_ms=3.500 reference_latency_max_ms=9.000 '
            'reference_latency_samples=600.000')
    assert process_bench.reference_timing_logged(['other line', line]) == {
        'reference_latency_p50_ms': 1.25, 'reference_latency_p99_ms': 3.5,
        'reference_latency_max_ms': 9.0, 'reference_latency_samples': 600.0}
    (tmp_path / 'twohost.json').write_text(json.dumps({'skipped': 'needs root'}))
    assert report.main([str(tmp_path)]) == 0
    assert 'not run: needs root' in capsys.readouterr().out
    run = {'steps': 600, 'a_to_b_bytes': 900, 'b_to_a_bytes': 600, 'a_to_b_bytes_per_step': 1.5,
           'b_to_a_bytes_per_step': 1.0, 'reference_latency_p50_ms': 1.25,
           'reference_latency_p99_ms': 3.5, 'reference_latency_max_ms': 9.0,
           'reference_latency_samples': 600.0}
    rt = dict(run, sched='SCHED_OTHER', missed_commands=2, late_cycles=3, protective_stop=0,
              bag_joint_states=600)
    ls = dict(run, rtf=2.5, max_tau_difference=0.0)
    (tmp_path / 'twohost.json').write_text(json.dumps({'lockstep': ls, 'realtime': rt}))
    assert report.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert '2.50x (600 steps); 0.0e+00 N m' in out
    assert 'two hosts, real time: reference latency at the controller' in out
    assert '1.25 / 3.50 / 9.00 (600 references)' in out


def test_two_host_environment_and_command():
    """Each host's ROS environment and the wrapper every process of a host runs under."""
    from nnref.bench.hosts import TwoHosts

    hosts = TwoHosts()  # names only: nothing is created before up()
    assert hosts.a.namespace != hosts.b.namespace and hosts.a.peer == hosts.b.address
    subnet = hosts.a.environment(42, 'subnet', base={'ROS_STATIC_PEERS': 'x', 'KEEP': '1'})
    assert subnet['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and 'ROS_STATIC_PEERS' not in subnet
    assert subnet['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4' and subnet['ROS_DOMAIN_ID'] == '42'
    assert subnet['KEEP'] == '1'
    static = hosts.b.ros_environment(42, 'static')
    assert static['ROS_STATIC_PEERS'] == hosts.a.address
    assert static['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    command = hosts.a.command(['echo', 'hi'])
    assert command[:4] == ['ip', 'netns', 'exec', hosts.a.namespace]
    assert '/dev/shm' in ' '.join(command) and command[-2:] == ['echo', 'hi']
    with pytest.raises(ValueError):
        hosts.a.ros_environment(42, 'multicast')
