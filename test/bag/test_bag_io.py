# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Bag layer: independent writers (mcap, rosbags) read back by the numpy reader.

Tolerance: values are float64 through CDR, so they round-trip exactly; time
is stored in integer ns, so ``t`` agrees to 1 ns and every metric to a
relative 1e-9 (convergence times to 1 ns).
"""

import json
import math
from pathlib import Path

from mcap.writer import CompressionType, Writer as McapFileWriter
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer as RosbagsWriter

from eha_control import contract
from eha_control.bag import BagError, BagWriter, read_run, read_trajectory
from eha_control.bag import cdr
from eha_control.bag.recover import recover
from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
from eha_control.bag.writer import typestore
from eha_control.analysis.metrics import compute_metrics

TS = typestore()


def assert_metrics_equal(a, b, rel=1e-9, abs_=2e-9):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float) and isinstance(b[k], float):
            assert math.isclose(a[k], b[k], rel_tol=rel, abs_tol=abs_), (k, a[k], b[k])
        else:
            assert a[k] == b[k], (k, a[k], b[k])


def _js(stamp_ns, names, position=(), velocity=(), effort=(), frame_id=''):
    sec, nsec = divmod(int(stamp_ns), 10**9)
    T = TS.types
    return T['sensor_msgs/msg/JointState'](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id=frame_id),
        name=list(names), position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float), effort=np.array(effort, dtype=float))


def _fp(stamp_ns, p, frame_id=''):
    sec, nsec = divmod(int(stamp_ns), 10**9)
    T = TS.types
    return T['sensor_msgs/msg/FluidPressure'](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id=frame_id),
        fluid_pressure=float(p), variance=0.5)


def _ser(msg):
    return bytes(TS.serialize_cdr(msg, msg.__msgtype__))


def contract_messages(traj, ns='/eha', frame_id='rig_frame'):
    """Yield (topic, type, log_ns, message) for a trajectory, via rosbags' types."""
    st_names = ['y_ref', 'v_ref', 'd2_hat', 'd3_hat', 'd5_hat', 'v_hat']
    for k in range(len(traj)):
        s = int(round(traj['t'][k] * 1e9))
        yield f'{ns}/piston', cdr.JOINT_STATE, s + 1000, _js(
            s, ['piston'], [traj['y'][k]], frame_id=frame_id)
        yield f'{ns}/load_pressure', cdr.FLUID_PRESSURE, s + 1000, _fp(
            s, traj['p_load'][k], frame_id)
        yield f'{ns}/spool', cdr.JOINT_STATE, s + 1000, _js(
            s, ['spool'], [traj['spool'][k]], frame_id=frame_id)
        yield f'{ns}/valve_command', cdr.JOINT_STATE, s + 5000, _js(
            s, ['valve'], effort=[traj['u'][k]])
        yield f'{ns}/ftdotc_node/state', cdr.JOINT_STATE, s + 5000, _js(
            s, st_names, [traj[c][k] for c in st_names])
        yield f'{ns}/sim/truth', cdr.JOINT_STATE, s + 1000, _js(
            s, ['velocity', 'd2', 'd3', 'd5'],
            [traj['v'][k], traj['d2'][k], traj['d3'][k], traj['d5'][k]])


def _subset(traj):
    from eha_control.trajectory import Trajectory
    keep = ('t', 'y', 'y_ref', 'v', 'v_ref', 'p_load', 'spool', 'u',
            'd2', 'd3', 'd5', 'd2_hat', 'd3_hat', 'd5_hat', 'v_hat')
    return Trajectory({c: traj[c] for c in keep})


@pytest.mark.parametrize('kind,msgtype', [
    ('js', cdr.JOINT_STATE), ('js2', cdr.JOINT_STATE), ('fp', cdr.FLUID_PRESSURE)])
def test_encoders_match_rosbags(kind, msgtype):
    if kind == 'js':
        ref = _ser(_js(1_500_000_123, ['piston'], [0.25], frame_id='ab'))
        mine = cdr.encode_joint_state(1_500_000_123, ['piston'], [0.25], frame_id='ab')
    elif kind == 'js2':
        ref = _ser(_js(7, ['a', 'bcd', 'efghij'], [1, 2, 3], [4, 5, 6], [7, 8, 9], 'xyz'))
        mine = cdr.encode_joint_state(7, ['a', 'bcd', 'efghij'], [1, 2, 3], [4, 5, 6],
                                      [7, 8, 9], 'xyz')
    else:
        ref = _ser(_fp(3 * 10**9 + 4, 123.5, 'p'))
        mine = cdr.encode_fluid_pressure(3 * 10**9 + 4, 123.5, 0.5, 'p')
    assert mine == ref
    lay = cdr.layout_of(msgtype, ref, 0, len(ref))
    assert lay.length == len(ref)


def test_synthetic_bag_metrics_equal_source(tmp_path):
    traj = synthetic_trajectory(duration=3.0, seed=1)
    counts = write_trajectory_bag(traj, tmp_path / 'bag', metadata={'gains': {'k1': 2.5}})
    assert counts['/eha/piston'] == len(traj)
    back = read_trajectory(tmp_path / 'bag')
    assert len(back) == len(traj)
    assert np.max(np.abs(back['t'] - traj['t'])) < 1e-9
    for c in traj.names:
        if c != 't':
            np.testing.assert_array_equal(back[c], traj[c], err_msg=c)
    assert_metrics_equal(compute_metrics(back), compute_metrics(traj))
    run = read_run(tmp_path / 'bag')
    assert run.metadata['gains'] == {'k1': 2.5}
    assert run.info.closed and not run.info.truncated
    assert run.info.expected == run.info.counts
    assert len(run.diagnostics) == 3


def test_independent_mcap_writer_single_file(tmp_path):
    """A .mcap written with the mcap library (zstd chunks, frame ids) reads back."""
    traj = _subset(synthetic_trajectory(duration=1.0, seed=2))
    path = tmp_path / 'run.mcap'
    with open(path, 'wb') as f:
        w = McapFileWriter(f, chunk_size=20_000, compression=CompressionType.ZSTD)
        w.start(profile='ros2', library='test')
        chans = {}
        for topic, typ, log, msg in contract_messages(traj):
            if topic not in chans:
                msgdef, _ = TS.generate_msgdef(typ, ros_version=2)
                sid = w.register_schema(typ, 'ros2msg', msgdef.encode())
                chans[topic] = w.register_channel(topic, 'cdr', sid)
            w.add_message(chans[topic], log_time=log, data=_ser(msg), publish_time=log)
        w.finish()
    run = read_run(path)
    assert run.topic('piston').frame_id == 'rig_frame'
    back = read_trajectory(path)
    for c in traj.names:
        np.testing.assert_allclose(back[c], traj[c], rtol=0, atol=1e-9 if c == 't' else 0)
    assert_metrics_equal(compute_metrics(back), compute_metrics(traj))


def test_independent_rosbags_writer_directory(tmp_path):
    """A bag directory from plain rosbags (1 MiB chunks), other namespace."""
    traj = _subset(synthetic_trajectory(duration=1.0, seed=3))
    bag = tmp_path / 'bag'
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.set_custom_data('eha_control.run', '{"controller": "ftdotc"}')
        conns = {}
        for topic, typ, log, msg in contract_messages(traj, ns='/rig2'):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=TS)
            w.write(conns[topic], log, _ser(msg))
    run = read_run(bag)
    assert run.namespace == '/rig2'
    assert run.metadata == {'controller': 'ftdotc'}
    back = read_trajectory(bag)
    np.testing.assert_array_equal(back['u'], traj['u'])
    assert_metrics_equal(compute_metrics(back), compute_metrics(traj))


def test_changing_layout_within_a_channel(tmp_path):
    """A state whose field set changes mid-run (a 0.1 bag: its former name): NaN where absent."""
    bag = tmp_path / 'bag'
    with BagWriter(bag) as w:
        w.add_topic('/eha/ftdotc_node/state', cdr.JOINT_STATE)
        for k in range(300):
            names = ['y_ref', 'v_ref'] if k < 100 or k >= 200 else ['y_ref', 'mu', 'v_ref']
            vals = [k * 1.0, -k * 1.0] if len(names) == 2 else [k * 1.0, 9.0, -k * 1.0]
            w.write('/eha/ftdotc_node/state', k, cdr.encode_joint_state(k * 10**6, names, vals))
    td = read_run(bag).topic('ftdotc_node/state')
    np.testing.assert_array_equal(td.joint('y_ref'), np.arange(300.0))
    np.testing.assert_array_equal(td.joint('v_ref'), -np.arange(300.0))
    mu = td.joint('mu')
    assert np.all(mu[100:200] == 9.0) and np.all(np.isnan(mu[:100])) and np.all(
        np.isnan(mu[200:]))
    np.testing.assert_array_equal(td.stamp_ns, np.arange(300) * 10**6)


def test_truncated_mcap_reads_complete_chunks(tmp_path):
    traj = synthetic_trajectory(duration=2.0, seed=4)
    bag = tmp_path / 'bag'
    write_trajectory_bag(traj, bag, chunk_bytes=16 * 1024)
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'cut.mcap').write_bytes(data[:len(data) // 2])
    run = read_run(cut)
    info = run.info
    assert info.truncated and not info.closed and info.lost_bytes > 0
    assert 'TRUNCATED' in info.summary() and 'NOT CLOSED' in info.summary()
    y = run.topic('piston').joint('piston')
    assert 0.3 * len(traj) < len(y) < 0.6 * len(traj)
    np.testing.assert_array_equal(y, traj['y'][:len(y)])
    # Lost: the partial chunk at the cut, at most one 16 KiB chunk of messages.
    assert 0 < info.lost_bytes <= 16 * 1024 + 4096
    assert 0 < info.lost_messages_estimate < 16 * 1024 / 40
    back = read_trajectory(cut)
    np.testing.assert_array_equal(back['u'], traj['u'][:len(back)])


def test_recover_makes_rosbags_readable(tmp_path):
    traj = synthetic_trajectory(duration=0.5, seed=5)
    bag = tmp_path / 'bag'
    w = BagWriter(bag, metadata={'gains': {'k2': 1}})
    w.add_topic('/eha/piston', cdr.JOINT_STATE)
    for k, y in enumerate(traj['y']):
        w.write('/eha/piston', k, cdr.encode_joint_state(k, ['piston'], [y]))
    w.abort()
    assert not (bag / 'metadata.yaml').exists()
    counts = recover(bag, tmp_path / 'fixed')
    assert counts == {'/eha/piston': len(traj)}
    with AnyReader([tmp_path / 'fixed'], default_typestore=TS) as r:
        ys = [r.deserialize(raw, c.msgtype).position[0] for c, _, raw in r.messages()]
    np.testing.assert_array_equal(ys, traj['y'])
    assert read_run(tmp_path / 'fixed').metadata['gains'] == {'k2': 1}


def test_error_not_a_bag(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        read_run(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='not a bag'):
        read_run(tmp_path / 'empty')
    (tmp_path / 'x.mcap').write_text('hello, not mcap')
    with pytest.raises(BagError, match='not an MCAP file'):
        read_run(tmp_path / 'x.mcap')


def test_error_missing_contract_topics(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as w:
        w.add_topic('/eha/piston', cdr.JOINT_STATE)
        w.add_topic('/eha/spool', cdr.JOINT_STATE)
        for k in range(10):
            w.write('/eha/piston', k, cdr.encode_joint_state(k, ['piston'], [0.0]))
    with pytest.raises(BagError) as exc:
        read_trajectory(bag)
    msg = str(exc.value)
    for t in ('/eha/load_pressure', '/eha/spool', '/eha/valve_command',
              '/eha/ftdotc_node/state'):
        assert t in msg
    assert '/eha/piston (10)' in msg


def test_missed_command_is_held(tmp_path):
    traj = synthetic_trajectory(duration=0.2, seed=6)
    write_trajectory_bag(traj, tmp_path / 'bag', drop_commands=[50, 51])
    back = read_trajectory(tmp_path / 'bag')
    assert back['u'][50] == traj['u'][49] and back['u'][51] == traj['u'][49]
    assert back['u'][52] == traj['u'][52]


def test_bag_path_must_not_exist(tmp_path):
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path)
    assert Path(tmp_path).exists()


def test_contract_names_used():
    assert contract.topic('/eha', contract.PISTON) == '/eha/piston'


# -- every bag a lab has: rosbag2 kinds made here with rosbags' writer --------------

def _raw_messages(bag):
    """Return [(topic, type, log_ns, payload)] of a bag in file order, read by mcap."""
    from mcap.reader import make_reader
    out = []
    with open(next(Path(bag).glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        for schema, ch, msg in reader.iter_messages(log_time_order=False):
            out.append((ch.topic, schema.name, msg.log_time, bytes(msg.data)))
    return out


def _rosbags_bag(path, messages, custom, storage=StoragePlugin.MCAP, compression=None):
    from rosbags.rosbag2 import Writer
    w = Writer(path, version=9, storage_plugin=storage)
    if compression:
        w.set_compression(compression, Writer.CompressionFormat.ZSTD if hasattr(
            Writer, 'CompressionFormat') else _zstd_format())
    w.open()
    for k, v in custom.items():
        w.set_custom_data(k, v)
    conns = {}
    for topic, typ, log, data in messages:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, typ, typestore=TS)
        w.write(conns[topic], log, data)
    w.close()


def _zstd_format():
    from rosbags.rosbag2.enums import CompressionFormat
    return CompressionFormat.ZSTD


def _split_bag(path, messages, custom, parts=3):
    """Write a bag split into ``parts`` files, as ``ros2 bag record --max-bag-duration`` does."""
    import yaml
    path.mkdir()
    infos, files = [], []
    size = -(-len(messages) // parts)
    for i in range(parts):
        part = path.parent / f'{path.name}_part{i}'
        _rosbags_bag(part, messages[i * size:(i + 1) * size], custom)
        mcap = next(part.glob('*.mcap'))
        name = f'{path.name}_{i}.mcap'
        mcap.rename(path / name)
        info = yaml.safe_load((part / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        info['files'][0]['path'] = name
        infos.append(info)
        files.append(name)
    merged = dict(infos[0])
    merged['relative_file_paths'] = files
    merged['files'] = [i['files'][0] for i in infos]
    merged['message_count'] = sum(i['message_count'] for i in infos)
    counts = {}
    for info in infos:
        for t in info['topics_with_message_count']:
            name = t['topic_metadata']['name']
            counts.setdefault(name, dict(t, message_count=0))['message_count'] += t[
                'message_count']
    merged['topics_with_message_count'] = list(counts.values())
    (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': merged}))


def _unchunked_mcap(path, messages):
    """One unchunked .mcap (the fastwrite preset): messages straight after their channels."""
    path.mkdir()
    with open(path / f'{path.name}.mcap', 'wb') as f:
        w = McapFileWriter(f, use_chunking=False)
        w.start(profile='ros2', library='test')
        chans = {}
        for topic, typ, log, data in messages:
            if topic not in chans:
                msgdef, _ = TS.generate_msgdef(typ, ros_version=2)
                sid = w.register_schema(typ, 'ros2msg', msgdef.encode())
                chans[topic] = w.register_channel(topic, 'cdr', sid)
            w.add_message(chans[topic], log_time=log, data=data, publish_time=log)
        w.finish()


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Return a run written by the package's writer (as recorder_node does), and its messages."""
    base = tmp_path_factory.mktemp('kinds')
    traj = synthetic_trajectory(duration=2.0, seed=11)
    write_trajectory_bag(traj, base / 'original', metadata={'scenario': 'kinds'})
    return base, _raw_messages(base / 'original'), read_run(base / 'original')


KINDS = {
    'sqlite3': ('sqlite3', 'rosbags'),
    'sqlite3-message-zstd': ('sqlite3', 'rosbags'),
    'mcap-file-zstd': ('file-compressed', 'rosbags'),
    'mcap-message-zstd': ('message-compressed', 'rosbags'),
    'mcap-unchunked': ('unchunked mcap', 'fast'),
    'mcap-split': ('mcap', 'fast'),
}


@pytest.mark.parametrize('kind', sorted(KINDS))
def test_every_rosbag2_kind_reads_as_the_original(recorded, kind):
    """Same topics, counts, columns, metrics (1e-9), run metadata and diagnostics."""
    from rosbags.rosbag2.enums import CompressionMode
    base, messages, original = recorded
    custom = {'eha_control.run': json.dumps(original.metadata, sort_keys=True)}
    bag = base / kind
    if kind == 'sqlite3':
        _rosbags_bag(bag, messages, custom, StoragePlugin.SQLITE3)
    elif kind == 'sqlite3-message-zstd':
        _rosbags_bag(bag, messages, custom, StoragePlugin.SQLITE3, CompressionMode.MESSAGE)
    elif kind == 'mcap-file-zstd':
        _rosbags_bag(bag, messages, custom, compression=CompressionMode.FILE)
        assert next(bag.glob('*.mcap.zstd'))
    elif kind == 'mcap-message-zstd':
        _rosbags_bag(bag, messages, custom, compression=CompressionMode.MESSAGE)
    elif kind == 'mcap-split':
        _split_bag(bag, messages, custom)
    else:
        _unchunked_mcap(bag, messages)
    run = read_run(bag)
    assert (run.info.kind, run.info.reader) == KINDS[kind]
    assert run.info.counts == original.info.counts
    if kind != 'mcap-unchunked':         # no metadata.yaml there
        assert run.metadata == original.metadata
        assert run.info.expected == original.info.counts
    assert len(run.info.files) == (3 if kind == 'mcap-split' else 1)
    assert run.diagnostics == original.diagnostics
    for name, td in original.topics.items():
        back = run.topics[name]
        np.testing.assert_array_equal(back.receive_ns, td.receive_ns, err_msg=name)
        np.testing.assert_array_equal(back.stamp_ns, td.stamp_ns, err_msg=name)
        assert back.fields.keys() == td.fields.keys()
        for k in td.fields:
            np.testing.assert_array_equal(back.fields[k], td.fields[k], err_msg=f'{name} {k}')
    from eha_control.bag import trajectory_from_run
    assert_metrics_equal(compute_metrics(trajectory_from_run(run)),
                         compute_metrics(trajectory_from_run(original)))


def test_rosbags_reader_on_the_fast_kind_agrees(recorded):
    """reader='rosbags' on a chunked MCAP bag: the two paths give the same columns."""
    base, _, original = recorded
    run = read_run(base / 'original', reader='rosbags')
    assert run.info.reader == 'rosbags' and run.info.counts == original.info.counts
    for name, td in original.topics.items():
        for k in td.fields:
            np.testing.assert_array_equal(run.topics[name].fields[k], td.fields[k])
    with pytest.raises(BagError, match="reader 'x': must be one of auto, fast, rosbags"):
        read_run(base / 'original', reader='x')


def test_fast_reader_refuses_what_it_cannot_read(recorded, tmp_path):
    from rosbags.rosbag2.enums import CompressionMode
    base, messages, _ = recorded
    bag = tmp_path / 'msgzstd'
    _rosbags_bag(bag, messages[:200], {}, compression=CompressionMode.MESSAGE)
    with pytest.raises(BagError, match='message-compressed bag needs the rosbags reader'):
        read_run(bag, reader='fast')


def test_writer_is_on_public_apis_and_rosbags_is_unpinned():
    """
    bag/ and the recorder import only public modules and names of mcap and rosbags.

    So no rosbags release can break the writer through its internals, and
    requirements.txt and package.xml bound rosbags from below only; the
    installed (newest) rosbags reads what the writer wrote.
    """
    import ast
    import importlib.metadata
    root = Path(__file__).resolve().parents[2]
    public = {'mcap.writer', 'mcap.records', 'mcap.stream_reader', 'mcap.exceptions',
              'mcap.reader', 'mcap.data_stream', 'rosbags.interfaces', 'rosbags.typesys',
              'rosbags.highlevel'}
    sources = sorted((root / 'eha_control' / 'bag').glob('*.py')) + [
        root / 'eha_control' / 'nodes' / 'recorder_node.py']
    for f in sources:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and (
                    node.module.split('.')[0] in ('mcap', 'rosbags')):
                for alias in node.names:
                    assert not alias.name.startswith('_'), (f.name, node.module, alias.name)
                    assert node.module in public or (
                        f'{node.module}.{alias.name}' in public), (f.name, node.module)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    assert alias.name.split('.')[0] not in ('mcap', 'rosbags') or (
                        alias.name in public), (f.name, alias.name)
    from eha_control.bag import writer
    assert not hasattr(writer, 'ROSBAGS_RANGE')
    req = [line.split('#')[0].strip() for line in
           (root / 'requirements.txt').read_text().splitlines()]
    assert 'rosbags>=0.10.11' in req and not any(r.startswith('rosbags<') for r in req)
    xml = (root / 'package.xml').read_text()
    assert '<exec_depend version_gte="0.10.11">python3-rosbags-pip</exec_depend>' in xml
    assert 'version_lt' not in xml
    version = importlib.metadata.version('rosbags')
    print(f'rosbags {version}, mcap {importlib.metadata.version("mcap")}')
    assert tuple(int(x) for x in version.split('.')[:2]) >= (0, 10)


def test_written_layout_is_rosbag2s_with_real_crcs(tmp_path):
    """Header, schemas, channels, rosbag2 record, metadata.yaml; every CRC written, not 0."""
    import yaml
    from mcap import records as mrec
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    bag = tmp_path / 'bag'
    with BagWriter(bag, metadata={'scenario': 'layout'}, chunk_bytes=4096) as w:
        w.add_topic('/eha/piston', cdr.JOINT_STATE)
        w.add_topic('/eha/load_pressure', cdr.FLUID_PRESSURE)
        for k in range(500):
            w.write('/eha/piston', k, cdr.encode_joint_state(k, ['piston'], [k * 1e-3]))
            w.write('/eha/load_pressure', k, cdr.encode_fluid_pressure(k, 1e5))
    assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap', 'metadata.yaml']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (info['version'], info['storage_identifier'], info['ros_distro']) == (
        9, 'mcap', 'jazzy')
    assert info['relative_file_paths'] == ['bag.mcap'] and info['message_count'] == 1000
    assert json.loads(info['custom_data']['eha_control.run']) == {'scenario': 'layout'}
    topic = info['topics_with_message_count'][0]
    assert topic['message_count'] == 500
    assert topic['topic_metadata']['type_description_hash'] == TS.hash_rihs01(cdr.JOINT_STATE)
    assert topic['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    chunks, data_end = [], None
    with open(bag / 'bag.mcap', 'rb') as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, mrec.Header):
                assert rec.profile == 'ros2'
            elif isinstance(rec, mrec.Chunk):
                chunks.append(rec.uncompressed_crc)
            elif isinstance(rec, mrec.DataEnd):
                data_end = rec.data_section_crc
            elif isinstance(rec, mrec.Footer):
                assert rec.summary_crc != 0
    assert len(chunks) > 5 and all(chunks) and data_end
    with open(bag / 'bag.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            cdr.JOINT_STATE: 'ros2msg', cdr.FLUID_PRESSURE: 'ros2msg'}
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert yaml.safe_load(ch.metadata['offered_qos_profiles'])[0]['depth'] == 1000
            assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert sum(1 for _ in reader.iter_messages()) == 1000
    assert yaml.safe_load(meta['rosbag2']['serialized_metadata'])['ros_distro'] == 'jazzy'
    assert json.loads(meta['eha_control']['json']) == {'scenario': 'layout'}
    with AnyReader([bag], default_typestore=TS) as r:
        assert r.message_count == 1000
        assert {c.topic: c.msgcount for c in r.connections} == {
            '/eha/piston': 500, '/eha/load_pressure': 500}
        ys = [r.deserialize(raw, c.msgtype).position[0] for c, _, raw in r.messages()
              if c.topic == '/eha/piston']
    assert ys == [k * 1e-3 for k in range(500)]


def test_a_topic_without_messages_is_still_in_the_bag(tmp_path):
    """The MCAP writer puts a channel into a chunk only with a message: the summary has it."""
    bag = tmp_path / 'bag'
    with BagWriter(bag) as w:
        w.add_topic('/eha/piston', cdr.JOINT_STATE)
        w.add_topic('/eha/spool', cdr.JOINT_STATE)
        w.write('/eha/piston', 1, cdr.encode_joint_state(1, ['piston'], [0.5]))
    run = read_run(bag)
    assert run.info.topics == {'/eha/piston': cdr.JOINT_STATE, '/eha/spool': cdr.JOINT_STATE}
    assert run.info.counts == {'/eha/piston': 1, '/eha/spool': 0}


def _patch_pistons(mcap: Path, values, delta: float, n: int) -> int:
    """Add ``delta`` to the first ``n`` recorded piston values found in the file; return n."""
    import struct
    data = bytearray(mcap.read_bytes())
    done = 0
    for y in values:
        pat = struct.pack('<d', float(y))
        at = data.find(pat)
        if at < 0 or data.find(pat, at + 1) >= 0:
            continue                 # absent or ambiguous: another field may hold it
        data[at:at + 8] = struct.pack('<d', float(y) + delta)
        done += 1
        if done == n:
            break
    mcap.write_bytes(bytes(data))
    return done


def test_patched_piston_values_are_refused_by_their_crc(tmp_path, capsys):
    """
    Red team: 100 piston values +20 mm in a recorded bag analysed as max|e1| 20.4 mm, unwarned.

    Now the chunk CRC names the file and the chunk: the reader, the analysis,
    the recovery and mcap's own validating reader all refuse the bag.
    """
    from mcap.reader import make_reader
    from eha_control import cli
    from eha_control.bag.reader import BagCorrupt
    traj = synthetic_trajectory(duration=2.0, seed=21)
    bag = tmp_path / 'bag'
    write_trajectory_bag(traj, bag)
    before = compute_metrics(read_trajectory(bag))
    mcap = bag / 'bag.mcap'
    original = mcap.read_bytes()
    assert _patch_pistons(mcap, traj['y'][500:], 0.020, 100) == 100
    with pytest.raises(BagCorrupt) as exc:
        read_run(bag)
    msg = str(exc.value)
    assert '\n' not in msg and str(mcap) in msg and 'fails its CRC' in msg, msg
    assert 'chunk ' in msg and 'at byte' in msg, msg
    capsys.readouterr()
    assert cli.main(['analyze', str(bag), '--json', '--no-plots']) == 2
    out = capsys.readouterr()
    assert out.out == '' and str(mcap) in out.err and 'fails its CRC' in out.err
    assert len(out.err.strip().splitlines()) == 1, out.err
    with pytest.raises(BagCorrupt, match='fails its CRC'):
        read_run(bag, reader='rosbags')
    with pytest.raises(BagCorrupt, match='fails its CRC'):
        recover(bag, tmp_path / 'recovered')
    assert not (tmp_path / 'recovered').exists()
    with open(mcap, 'rb') as f, pytest.raises(ValueError, match='crc'):
        list(make_reader(f, validate_crcs=True).iter_messages())
    # the original bytes read again, with the metrics of before: the CRC was the refusal
    mcap.write_bytes(original)
    assert compute_metrics(read_trajectory(bag)) == before


def test_a_patched_byte_outside_the_chunks_fails_the_data_section_crc(tmp_path):
    """The run's parameters (an MCAP record before the first chunk) are covered too."""
    from eha_control.bag.reader import BagCorrupt
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration=0.3, seed=22), bag,
                         metadata={'note': 'abcdefgh'})
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    at = data.find(b'abcdefgh')
    assert 0 < at < 4096
    data[at] = ord('X')
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagCorrupt, match=r'the data section \(bytes 0 to \d+\) fails its CRC'):
        read_run(bag)


def test_an_undecodable_record_names_the_file(tmp_path):
    """Red team: "'utf-8' codec can't decode byte 0xa9" said nothing of which bag."""
    from eha_control.bag.reader import BagCorrupt
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration=0.3, seed=23), bag,
                         metadata={'note': 'abcdefgh'})
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    at = data.find(b'abcdefgh')
    data[at] = 0xa9                  # not UTF-8 in the run-parameter record's string
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagCorrupt) as exc:
        read_run(bag)
    assert str(mcap) in str(exc.value) and 'utf-8' in str(exc.value)


BAD_METADATA = {
    'relative_file_paths: 5': (
        lambda m: m['rosbag2_bagfile_information'].update(relative_file_paths=5) or m,
        'rosbag2_bagfile_information.relative_file_paths is an integer'),
    'a top-level list': (lambda m: [m], 'the document is a list'),
    'custom_data: 5': (
        lambda m: m['rosbag2_bagfile_information'].update(custom_data=5) or m,
        'rosbag2_bagfile_information.custom_data is an integer'),
    'custom_data value 5': (
        lambda m: m['rosbag2_bagfile_information']['custom_data'].update({'x': 5}) or m,
        'rosbag2_bagfile_information.custom_data.x is an integer'),
    'topics_with_message_count: a string': (
        lambda m: m['rosbag2_bagfile_information'].update(topics_with_message_count='x') or m,
        'rosbag2_bagfile_information.topics_with_message_count is a string'),
    'message_count: a string': (
        lambda m: m['rosbag2_bagfile_information']['topics_with_message_count'][0].update(
            message_count='many') or m,
        r'topics_with_message_count\[0\].message_count is a string'),
}


@pytest.mark.parametrize('case', sorted(BAD_METADATA))
def test_wrong_types_in_metadata_yaml_are_one_line(case, tmp_path, capsys):
    import yaml
    from eha_control import cli
    edit, want = BAD_METADATA[case]
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration=0.3, seed=24), bag)
    meta = bag / 'metadata.yaml'
    meta.write_text(yaml.safe_dump(edit(yaml.safe_load(meta.read_text()))))
    with pytest.raises(BagError, match=want) as exc:
        read_run(bag)
    assert str(meta) in str(exc.value) and '\n' not in str(exc.value)
    for command in (['analyze', str(bag), '--no-plots'], ['replay-observer', str(bag)],
                    ['identify', str(bag), '--out', str(tmp_path / 'id.yaml')],
                    ['compare', str(bag), str(bag)]):
        capsys.readouterr()
        assert cli.main(command) == 2, command
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(meta) in err, (command, err)


def test_metadata_yaml_not_utf8_names_the_file(tmp_path):
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration=0.3, seed=25), bag)
    meta = bag / 'metadata.yaml'
    meta.write_bytes(meta.read_bytes().replace(b'jazzy', b'jazz\xa9'))
    with pytest.raises(BagError, match=f'{meta}: unreadable metadata.yaml: .*utf-8'):
        read_run(bag)


def test_a_string_rig_in_the_run_metadata_is_one_report_line(tmp_path):
    """Red team: a string ``rig`` (a rig's name) in the run JSON crashed identify."""
    from eha_control.identification.data import load_record
    traj = synthetic_trajectory(duration=1.0, seed=26)
    bag = tmp_path / 'bag'
    write_trajectory_bag(traj, bag, metadata={'rig': 'paper', 'controller_params': 5})
    record = load_record(bag)
    assert any('rig is str' in line and "'paper'" in line for line in record.report)
    assert any('controller_params is not a mapping' in line for line in record.report)


KILLED_WRITER = r'''
import sys, time
from eha_control.bag import BagWriter, cdr
w = BagWriter(sys.argv[1], metadata={'scenario': 'killed'}, chunk_bytes=4096,
              chunk_seconds=3600.0)
w.add_topic('/eha/piston', cdr.JOINT_STATE)
for k in range(int(sys.argv[2])):
    w.write('/eha/piston', k, cdr.encode_joint_state(k, ['piston'], [float(k)]))
print(w.chunks, flush=True)
time.sleep(600)
'''


def test_a_sigkilled_writer_loses_only_its_open_chunk(tmp_path):
    """
    SIGKILL with complete chunks on disk and one open: exactly the open chunk is lost.

    Every complete chunk reads back (this reader and mcap's), with its CRC, and
    recover() makes a closed bag of them that rosbags reads.
    """
    import signal
    import subprocess
    import sys
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader
    bag = tmp_path / 'bag'
    child = subprocess.Popen([sys.executable, '-c', KILLED_WRITER, str(bag), '1000'],
                             stdout=subprocess.PIPE, text=True)
    try:
        chunks = int(child.stdout.readline())
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(30)
        child.stdout.close()
    assert chunks > 5
    assert sorted(p.name for p in bag.iterdir()) == ['.eha-space-reserve', 'bag.mcap']
    run = read_run(bag)
    assert not run.info.closed and not run.info.truncated and run.info.chunks == chunks
    y = run.topic('piston').joint('piston')
    np.testing.assert_array_equal(y, np.arange(len(y), dtype=float))
    # lost: the open chunk only, fewer messages than a 4 KiB chunk holds
    per_chunk = len(y) / chunks
    assert 0 < 1000 - len(y) <= per_chunk + 1, (len(y), per_chunk)
    assert run.metadata['scenario'] == 'killed'
    seen = 0
    with open(bag / 'bag.mcap', 'rb') as f:
        try:
            for _ in NonSeekingReader(f, validate_crcs=True).iter_messages(
                    log_time_order=False):
                seen += 1
        except EndOfFile:
            pass
    assert seen == len(y)
    counts = recover(bag, tmp_path / 'fixed')
    assert counts == {'/eha/piston': len(y)}
    with AnyReader([tmp_path / 'fixed'], default_typestore=TS) as r:
        assert r.message_count == len(y)
    assert read_run(tmp_path / 'fixed').metadata['scenario'] == 'killed'


def test_a_patched_summary_fails_its_crc(tmp_path):
    """The summary (schemas, channels, indexes) is covered by the footer's CRC."""
    import struct
    from eha_control.bag.reader import BagCorrupt
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration=0.3, seed=27), bag)
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    start = struct.unpack_from('<Q', data, len(data) - 8 - 29 + 9)[0]
    at = data.find(b'/eha/piston', start)     # the piston channel, repeated in the summary
    assert at > start
    data[at + 5] = ord('P')
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagCorrupt, match=rf'the summary \(bytes {start} to \d+\) fails its CRC'):
        read_run(bag)
