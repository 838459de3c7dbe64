from firmware.bridge.records import SPECS, Kind
from firmware.bridge.ring import RingReader, RingWriter, ring_bytes


def test_fifo_and_drop_oldest():
    buf = bytearray(ring_bytes(8))
    w, r = RingWriter(buf, 8), RingReader(buf)
    st = SPECS[Kind.EVENT].struct
    for i in range(20):
        w.write(st, Kind.EVENT, i, i, 1, 0, float(i))
    got = []
    while (d := r.read()) is not None:
        got.append(st.unpack_from(d)[5])
    assert got == [float(i) for i in range(12, 20)]
    assert r.dropped == 12


def test_half_written_record_is_not_returned():
    buf = bytearray(ring_bytes(4))
    w, r = RingWriter(buf, 4), RingReader(buf)
    st = SPECS[Kind.EVENT].struct
    w.write(st, Kind.EVENT, 0, 0, 1, 0, 1.0)
    view, off = w.slot_view()  # writer mid-record (seq odd)
    st.pack_into(view, off, Kind.EVENT, 1, 1, 1, 0, 2.0)
    assert r.read() is not None
    assert r.read() is None  # the second record is not committed yet
    w.commit()
    assert st.unpack_from(r.read())[5] == 2.0
