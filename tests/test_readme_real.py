"""The documentation pages' commands on the real recordings (``../shared/data/real/`` beside the
checkout, or through a lab set of the repository's) print what the pages show: the other half of
``test_readme`` (a file of its own, so that a parallel run's two workers each take one half)."""

from test_readme import ROOT, on_real_recordings, page_commands, run_shown


def test_the_pages_commands_on_the_real_recordings_print_what_they_show(tmp_path, real_data):
    """Run from a folder beside a link to the shared recordings, as from the checkout."""
    work = tmp_path / "checkout"
    work.mkdir()
    (tmp_path / "shared").symlink_to(real_data.parents[2])
    (work / "docs").symlink_to(ROOT / "docs")  # the lab sets, whose paths lead to ../shared
    commands = [(command, shown) for command, shown in page_commands() if on_real_recordings(command)]
    assert commands
    failures = [f for f in (run_shown(command, shown, work) for command, shown in commands) if f]
    assert not failures, "\n\n".join(failures)
