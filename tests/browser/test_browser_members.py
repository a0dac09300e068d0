"""A session's panel in the browser: its owner adds an expert and an observer by user
name and removes one; the observer sees the session read-only."""

import uuid

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import new_session
from conftest import VIEWPORT

PASSWORD = "a long enough password"


def test_the_owner_keeps_the_panel_and_an_observer_reads_only(page, live_server, browser):
    sid, _ = new_session(live_server, answers=0, name="Panel ward")
    tag = uuid.uuid4().hex[:6]
    expert, observer = f"expert-{tag}", f"observer-{tag}"
    live_server.add_user(expert)
    live_server.add_user(observer, PASSWORD)
    page.goto(f"/#/sessions/{sid}/query")
    panel = page.locator(".members-panel")
    expect(panel.locator(".member")).to_have_count(1)
    expect(panel.locator('.member[data-role="owner"]')).to_contain_text(live_server.user)
    for name, role in ((expert, "expert"), (observer, "observer")):
        panel.get_by_label("Add a user").fill(name)
        panel.get_by_label("Role").select_option(role)
        panel.get_by_role("button", name="Add").click()
        expect(panel.locator(f'.member[data-member="{name}"]')).to_have_attribute("data-role", role)
    expect(panel.locator(".member")).to_have_count(3)
    panel.get_by_role("button", name=f"Remove {expert}").click()
    expect(panel.locator(".member")).to_have_count(2)
    expect(panel.locator(f'.member[data-member="{expert}"]')).to_have_count(0)
    expect(page.locator(".read-only-note")).to_be_hidden()
    expect(page.locator(".btn-answer").first).to_be_enabled()

    context = browser.new_context(viewport=VIEWPORT, base_url=live_server.url)
    try:
        live_server.sign_in(context, observer, PASSWORD)
        theirs = context.new_page()
        errors = []
        theirs.on("pageerror", lambda e: errors.append(str(e)))
        theirs.goto(f"/#/sessions/{sid}/query")
        expect(theirs.locator(".read-only-note")).to_be_visible()
        expect(theirs.locator(".read-only-note")).to_contain_text("You observe this session")
        answers = theirs.locator(".btn-answer")
        expect(answers).to_have_count(3)
        for k in range(3):
            expect(answers.nth(k)).to_be_disabled()
        # The observer sees the panel, without its owner's controls.
        expect(theirs.locator(".members-panel .member")).to_have_count(2)
        expect(theirs.locator(".members-add")).to_have_count(0)
        theirs.keyboard.press("1")
        assert errors == []
    finally:
        context.close()
    http = live_server.client()
    assert http.get(f"/api/v1/sessions/{sid}").json()["n_answers"] == 0
