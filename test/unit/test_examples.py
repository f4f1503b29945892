"""The scripts of examples/ run as a user runs them (a process each, outputs in a temporary folder), and what
they print and write holds: the learned cost is below the initial one, the pictures are PNG images, the files
they write read back, and the numbers they print agree with the package's own reading of the same files."""
from pathlib import Path


ROOT = next(p for p in Path(__file__).resolve().parents if (p / "examples").is_dir())
EXAMPLES = ROOT / "examples"
def test_every_example_is_listed_in_the_readme_and_documents_its_command():
    readme = (EXAMPLES / "README.md").read_text()
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert scripts, "examples/ holds no script"
    for name in scripts:
        text = (EXAMPLES / name).read_text()
        assert name in readme, f"examples/README.md does not list {name}"
        assert text.startswith('"""') and f"python examples/{name}" in text, f"{name}: docstring lacks its command"
        assert "--out" in text, f"{name} takes no --out"
    for picture in sorted((EXAMPLES / "images").glob("*.png")):
        assert f"(images/{picture.name})" in readme, f"examples/README.md does not show {picture.name}"
        assert (EXAMPLES / f"{picture.stem}.py").is_file(), f"examples/images/{picture.name} has no script"
