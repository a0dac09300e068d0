"""Ranking queries: order by dragging and by keyboard, tie and untie neighbours, submit."""

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import card_ids, create_session, drag_card, place_all, screenshot, wait_for_query


def test_an_expert_orders_rankings_by_drag_and_keyboard_with_ties(page, live_server):
    sid = create_session(page, "Ranking, ward 5", mode="ranking", seed=5)
    http = live_server.client()

    def logged(k):
        return http.get(f"/api/sessions/{sid}/history").json()["entries"][k]["ranking"]

    submit = page.get_by_role("button", name="Submit ranking")
    cards = page.locator(".rank-card")

    # The first query has the two policies there are, and says why; nothing is placed yet.
    expect(page.locator("[data-explain]")).to_contain_text("Only 2 treatments have been demonstrated")
    expect(cards).to_have_count(0)
    expect(submit).to_be_disabled()
    place_all(page)
    # The keyboard puts B first.
    expect(cards).to_have_count(2)
    first, second = card_ids(page)
    cards.nth(1).focus()
    page.keyboard.press("ArrowUp")
    assert card_ids(page) == [second, first]
    expect(cards.first).to_be_focused()  # focus follows the moved card
    expect(page.locator("#announcer")).to_contain_text("moved to position 1 of 2")
    submit.click()
    wait_for_query(page, 1)
    assert logged(0) == [[second], [first]]

    # Three now: the mouse drags the last card to the top.
    place_all(page)
    expect(cards).to_have_count(3)
    order = card_ids(page)
    drag_card(page, 2, 0)
    assert card_ids(page) == [order[2], order[0], order[1]]
    drag_card(page, 0, 1)
    assert card_ids(page) == [order[0], order[2], order[1]]
    submit.click()
    wait_for_query(page, 2)
    assert logged(1) == [[order[0]], [order[2]], [order[1]]]

    # Four (k = 4): End sends a card to the bottom, ties group neighbours, = ungroups.
    place_all(page)
    expect(cards).to_have_count(4)
    expect(page.locator(".ranking-charts .js-plotly-plot")).to_have_count(4)
    order = card_ids(page)
    cards.nth(0).focus()
    page.keyboard.press("End")
    order = order[1:] + order[:1]
    assert card_ids(page) == order
    cards.nth(0).get_by_role("button", name="as equally good").click()  # a tie by mouse
    expect(cards.nth(0).locator(".tie-toggle")).to_have_attribute("aria-pressed", "true")
    cards.nth(2).focus()
    page.keyboard.press("=")  # a tie by keyboard …
    page.keyboard.press("=")  # … undone …
    expect(cards.nth(2).locator(".tie-toggle")).to_have_attribute("aria-pressed", "false")
    page.keyboard.press("=")  # … and made again
    expect(cards.nth(2)).to_have_attribute("aria-label", f"{_label(cards, 2)}: place 3 of 4, "
                                           f"equally good as {_label(cards, 3)}")
    expect(page.locator(".rank-place")).to_have_text(["1=", "1=", "3=", "3="])
    screenshot(page, "query-ranking")
    submit.click()
    wait_for_query(page, 3)
    assert [sorted(level) for level in logged(2)] == [sorted(order[:2]), sorted(order[2:])]


def _label(cards, k):
    return cards.nth(k).get_attribute("data-label")
