import numpy as np

from overactuated.studies.parallel import map_chunks


def test_map_chunks_in_order():
    chunks = [np.arange(i, i + 5) for i in range(0, 50, 5)]
    out = map_chunks(lambda c: c.sum(), chunks)
    assert out == [c.sum() for c in chunks]
