"""Offline: every view loads from the server alone, and two guards keep it so."""

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import Error, expect

from app_driver import open_view
from factories import FAST


def test_every_view_loads_with_the_network_cut_off(page, live_server):
    http = live_server.client()
    # A near-random expert (β = 1) soon contradicts itself: seed 3 does within six answers.
    sid = http.post("/api/sessions", json={
        "name": "Offline ward", "seed": 3, "settings": FAST, "query_mode": "ranking",
        "expert": {"kind": "emulated", "noise": {"kind": "stochastic", "beta": 1}}}).json()["id"]
    conflicts = http.post(f"/api/sessions/{sid}/auto", json={"n": 6}).json()["conflicts"]
    assert conflicts
    page.goto(f"/#/sessions/{sid}/query")
    expect(page.locator(".query-view .js-plotly-plot")).to_have_count(4)
    shown = page.locator("[data-conflicts] li")
    expect(shown).to_have_count(len(conflicts))
    expect(shown.first).to_contain_text("ordered in a circle")
    for view, selector in [("Best policy", ".best-view .js-plotly-plot"),
                           ("What it learned", ".learned-view .js-plotly-plot"),
                           ("History & replay", ".entry .js-plotly-plot"),
                           ("Sessions", "tbody tr")]:
        open_view(page, view)
        if view == "What it learned":  # the words first, the heatmaps on demand
            expect(page.locator("[data-regions]")).to_be_visible()
            page.get_by_text("Show every weight as heatmaps").click()
        expect(page.locator(selector).first).to_be_visible()
    assert page.watch.external == []

    # The test's guard: a request to another host is aborted and recorded …
    elsewhere = page.context.new_page()
    with pytest.raises(Error):
        elsewhere.goto("https://cdn.example.org/plotly.min.js")
    elsewhere.close()
    assert page.watch.external == ["https://cdn.example.org/plotly.min.js"]
    page.watch.external.clear()

    # … and the app's own: its Content-Security-Policy refuses other hosts
    # before the network is asked.
    page.watch.allow(r"Content Security Policy")
    refused = page.evaluate("""() => fetch('https://cdn.example.org/x.js')
                                 .then(() => false, () => true)""")
    assert refused and page.watch.external == []
    assert any("Content Security Policy" in m for m in page.watch.console)


def test_the_api_docs_render_every_operation_with_the_network_cut_off(signed_out_page,
                                                                      live_server):
    # Swagger UI and ReDoc come from the server (fastapi-offline's files), not a CDN.
    page = signed_out_page
    paths = live_server.client().get("/openapi.json").json()["paths"]
    operations = sum(len(methods) for methods in paths.values())
    page.goto("/docs")
    expect(page.locator(".opblock")).to_have_count(operations)
    expect(page.locator(".opblock-summary-path", has_text="/api/v1/sessions/{session_id}/answers")
           ).to_have_count(1)
    page.goto("/redoc")
    expect(page.locator("[data-section-id^='operation/']")).to_have_count(operations)
    assert page.watch.external == []
