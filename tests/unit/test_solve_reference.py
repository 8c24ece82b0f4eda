"""The time tagging and clock stages publish the same solution messages, field for field and bit
for bit, as `hipcal solve` did before the windows component (framework/windows.py) carried
them: the recording in tests/data/reference_sample.npz (tools/record_solve_reference.py) of
the sample bag. The stress case (1.5 days with the heater break) is in test_time_tagging.py,
on that module's simulation."""
from helpers import reference


def test_the_sample_bag_gives_the_recorded_solutions():
    out = reference.solve_chain(reference.SAMPLE_RAW, goldstone_from_launch=False)
    assert sum(1 for t, _ in out if t == reference.CLOCK_TOPIC) == 3
    assert reference.differences(reference.DATA / "reference_sample.npz", out,
                                 reference.TOPICS) == []
