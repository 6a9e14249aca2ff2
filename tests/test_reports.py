"""The reports' headline: the first clause of a message, short enough for Blender's status bar."""

from addon import module

reports = module("reports")

LONG_RUN = ("Solved 'Camera' on 122 of frames 1-200, rms 14.1 px; 78 frames kept the previous camera: frames 3-80 "
            "(no pin active (intervals, disabled pins, zero weights or missing markers)); the pins cannot all be "
            "matched")  # fmt: skip
LONG_POOR = ("The pins cannot all be matched: 'Camera' is at the best fit, rms 12.4 px over 12 pins, 9 iterations; "
             "largest errors: Pin 'Cube:3' 40.1 px, Pin 'Cube:5' 12.0 px. Check those pins' targets and points")


class Op:
    def __init__(self):
        self.said = []

    def report(self, level, message):
        self.said.append((next(iter(level)), message))


def test_the_headline_is_the_first_clause():
    assert reports.headline(LONG_RUN) == "Solved 'Camera' on 122 of frames 1-200, rms 14.1 px"
    assert reports.headline(LONG_POOR) == "The pins cannot all be matched"
    assert reports.headline("Added 8 pins to 'Camera'") == "Added 8 pins to 'Camera'"


def test_a_clause_with_no_break_is_cut_at_a_word():
    text = "word " * 40
    short = reports.headline(text)
    assert short.endswith("…") and len(short) <= reports.HEADLINE_CHARS + 1 and "wor…" not in short


def test_a_long_report_goes_whole_to_the_info_log_then_its_headline_to_the_status_bar():
    op = Op()
    reports.report(op, "WARNING", LONG_RUN)
    assert op.said == [("INFO", LONG_RUN), ("WARNING", "Solved 'Camera' on 122 of frames 1-200, rms 14.1 px"
                                                        + reports.MORE)]  # fmt: skip
    op = Op()
    reports.report(op, "INFO", "Added 8 pins to 'Camera'")
    assert op.said == [("INFO", "Added 8 pins to 'Camera'")]
