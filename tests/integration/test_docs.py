"""The documentation site: builds offline in strict mode; every reference into docs/ exists.

``mkdocs build --strict`` fails on a missing page, a broken link or a broken anchor
(``validation`` in ``mkdocs.yml``). The CLI reference is generated from the click commands
by ``mkdocs-click`` during the build; the model list of docs/rho-models.md by
``tests/docs_gen.py`` (checked here to be current).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PACKAGES = ("controllers", "rho_models", "verify", "reports")

pytest.importorskip("mkdocs", reason="the docs extra (mkdocs-material, mkdocs-click) is not installed")
pytest.importorskip("material", reason="the docs extra (mkdocs-material) is not installed")
pytest.importorskip("mkdocs_click", reason="the docs extra (mkdocs-click) is not installed")

# Files owned by the project lead that still cite the old maths notes; the replacements are
# listed in the issue-13 report. Remove an entry once its file is updated (the test then
# checks that file too).
PENDING_LEAD: set[str] = set()


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NO_MKDOCS_2_WARNING="1")
    # no network: proxies pointing nowhere make any download attempt fail loudly
    env.update(http_proxy="http://127.0.0.1:9", https_proxy="http://127.0.0.1:9",
               HTTP_PROXY="http://127.0.0.1:9", HTTPS_PROXY="http://127.0.0.1:9")
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "WARNING" not in res.stderr, res.stderr
    return out


def _nav_pages() -> list[str]:
    text = (ROOT / "mkdocs.yml").read_text()
    return re.findall(r":\s*([\w-]+\.md)\s*$", text, flags=re.M)


def test_every_page_is_built_and_in_the_nav(site: Path) -> None:
    pages = sorted(p.name for p in DOCS.glob("*.md"))
    assert sorted(_nav_pages()) == pages
    for name in pages:
        html = site / ("index.html" if name == "index.md" else f"{name[:-3]}/index.html")
        assert html.is_file(), name


def test_the_cli_reference_lists_every_command(site: Path) -> None:
    from verify.cli import cli

    html = (site / "cli" / "index.html").read_text()
    assert "Sentinel" not in html  # click's internal UNSET default must not leak into the page
    for name, cmd in cli.commands.items():
        assert f'id="cbfcert-{name}"' in html, name
        for param in cmd.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("--"):
                    assert opt in html, (name, opt)


def test_the_trusted_base_and_certificate_pages_exist(site: Path) -> None:
    tb = (DOCS / "trusted-base.md").read_text()
    assert tb.startswith("# What verify-certificate trusts")
    assert "verify/commands/verify_certificate.py" in tb
    cert = (DOCS / "certificate.md").read_text()
    for key in ("created_utc", "command", "tool", "timings", "digest", "pieces[].certificate",
                "counterexample", "integration"):
        assert f"`{key}`" in cert, key


def test_the_generated_model_list_is_current() -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import docs_gen
    finally:
        sys.path.pop(0)
    text = (DOCS / "rho-models.md").read_text()
    assert docs_gen.render(text) == text, "run: PYTHONPATH=. python tests/docs_gen.py --update"
    import rho_models

    for m in rho_models.describe_models():
        assert f"### `{m['name']}`" in text and m["source"] in text


def _repo_text_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "mkdocs.yml", ROOT / "pyproject.toml"]
    for top in (*PACKAGES, "docs", "examples", "tests", ".ci"):
        for p in (ROOT / top).rglob("*"):
            if p.is_file() and p.suffix in {".py", ".md", ".toml", ".typ", ".json", ".yml", ""} \
                    and "results" not in p.parts and "__pycache__" not in p.parts:
                files.append(p)
    return files


_DOC_REF = re.compile(r"docs/([\w-]+\.md)(?:#([\w-]+))?")


def test_every_reference_into_docs_exists(site: Path) -> None:
    """``docs/page.md#anchor`` in code, messages, README and docs names a page and a heading."""
    bad = []
    me = Path(__file__).resolve()
    for f in _repo_text_files():
        if f.resolve() == me:
            continue
        for m in _DOC_REF.finditer(f.read_text(encoding="utf-8", errors="replace")):
            page, anchor = m.group(1), m.group(2)
            html = site / ("index.html" if page == "index.md" else f"{page[:-3]}/index.html")
            if not html.is_file():
                bad.append(f"{f.relative_to(ROOT)}: {m.group(0)} (no such page)")
            elif anchor and f'id="{anchor}"' not in html.read_text():
                bad.append(f"{f.relative_to(ROOT)}: {m.group(0)} (no such heading)")
    assert not bad, "\n".join(bad)


def test_nothing_cites_the_private_maths_notes() -> None:
    """Users only have the repository: no MATH.md, no ../shared (the docs replace them)."""
    bad = []
    me = Path(__file__).resolve()
    for f in _repo_text_files():
        rel = f.relative_to(ROOT).as_posix()
        if f.resolve() == me or rel in PENDING_LEAD:
            continue
        for n, line in enumerate(f.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if any(s in line for s in ("MATH.md", "../shared", "shared/spec", "shared/reference")):
                bad.append(f"{rel}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)
