"""The README and the user guide cannot rot: every page's worked examples (the ```` ```bash test ````
blocks) run as written, in a folder that looks like the checkout (``cases/``, ``bench/``,
``tests/``), with this interpreter's ``tdem`` and ``python`` first on the PATH; and every relative
link of the README and the guide leads to a file and, with ``#anchor``, to a heading there."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GUIDE = REPO / "docs" / "guide"
EXAMPLE = re.compile(r"^```bash test\n(.*?)^```", re.S | re.M)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", sorted(GUIDE.glob("*.md")), ids=lambda page: page.name)
def test_the_worked_examples_of_each_guide_page_run(page, tmp_path):
    blocks = EXAMPLE.findall(page.read_text(encoding="utf-8"))
    assert blocks, f"{page.name} has no worked example (a ```bash test block)"
    for name in ("cases", "bench", "tests"):
        (tmp_path / name).symlink_to(REPO / name)
    environment = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    for block in blocks:
        done = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=environment,
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"{page.name}:\n{block}\n--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"


def _anchors(markdown: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    anchors = set()
    for line in markdown.splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            anchors.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return anchors


def test_every_link_of_the_readme_and_the_guide_leads_somewhere():
    broken = []
    for page in [REPO / "README.md", *sorted(GUIDE.glob("*.md")), REPO / "docs" / "reproduce" / "README.md"]:
        text = page.read_text(encoding="utf-8")
        for target in LINK.findall(text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            if not file.exists():
                broken.append(f"{page.name}: {target} (no such file)")
            elif anchor and file.suffix == ".md" and anchor not in _anchors(file.read_text(encoding="utf-8")):
                broken.append(f"{page.name}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def test_the_readme_fits_on_a_few_screens_and_opens_with_its_two_commands():
    """A front page, not a manual: the two commands, what tdem is, the thesis' question answered
    with its tables, a tour and the guide's links (the 57 kB README of old held everything)."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(readme) < 11000
    assert readme.index("# run the main job") < readme.index("# run the tests") < readme.index("## The user guide")
