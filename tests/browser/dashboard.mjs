// Browser tests of the dashboard: drives Debian's Chromium headless with playwright-core
// (from web/node_modules, never a downloaded browser) against a running testbed-server.
// Started by tests/browser/dashboard_test.cpp, which owns the server and the robot
// daemons; this script only loads pages, clicks, and checks the server's API.
//
//   node dashboard.mjs --base http://127.0.0.1:PORT --token TOKEN --case NAME --artifacts DIR
//
// The page gets the server's token as testbed-server hands it out (/#token=TOKEN) before
// each case but `notoken`; the script's own API calls send it on changes.
//
// Exit 0 when the case passed; 1 with the reason on stderr otherwise. Waits are bounded
// polls of a condition (hang guards), never timing assertions.
import { createRequire } from 'node:module';
import { mkdirSync, rmSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '..', '..', 'web', 'package.json'));
const { chromium } = require('playwright-core');

const args = Object.fromEntries(
  process.argv.slice(2).reduce((acc, a, i, all) => (a.startsWith('--') ? [...acc, [a.slice(2), all[i + 1]]] : acc), []));
const base = args.base;
const token = args.token;
const artifacts = args.artifacts;
mkdirSync(artifacts, { recursive: true });

class Failure extends Error {}
function check(cond, message) { if (!cond) throw new Failure(message); }
function log(...m) { console.log('[browser]', ...m); }

async function api(method, route, body, { auth = true } = {}) {
  const headers = { 'content-type': 'application/json' };
  if (auth && method !== 'GET') headers.authorization = `Bearer ${token}`;
  const r = await fetch(base + route, {
    method, body: body === undefined ? undefined : (typeof body === 'string' ? body : JSON.stringify(body)),
    headers });
  const text = await r.text();
  let json = null;
  try { json = JSON.parse(text); } catch { /* not JSON */ }
  return { status: r.status, json, text, type: r.headers.get('content-type') };
}

// Polls `f` (async, returns a truthy value when done) every 100 ms; fails after `guard_ms`.
async function until(what, f, guard_ms = 20000) {
  const end = Date.now() + guard_ms;
  let last;
  for (;;) {
    last = await f();
    if (last) return last;
    if (Date.now() > end) throw new Failure(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

async function experiment(id) { return (await api('GET', `/api/experiments/${id}`)).json; }

// Creates an experiment from a scenario of the server's scenario folder and starts it
// once every daemon is assigned.
async function create_and_start(name) {
  const sc = (await api('GET', `/api/scenarios/${name}`)).json;
  const c = await api('POST', '/api/experiments', sc);
  check(c.status === 201, `create ${name}: ${c.status} ${c.text}`);
  const id = c.json.id;
  await until(`experiment ${id} to start`, async () => (await api('POST', `/api/experiments/${id}/start`)).status === 200);
  return id;
}

async function run_to_end(name) {
  const id = await create_and_start(name);
  await until(`experiment ${id} to finish`, async () => (await experiment(id)).status === 'finished', 60000);
  return id;
}

// The poses in a table with rows tr[data-robot] and cells td.x / td.y.
async function poses(page, table) {
  return page.$$eval(`${table} tr[data-robot]`, (rows) => Object.fromEntries(rows.map((r) => [
    r.dataset.robot, [parseFloat(r.querySelector('td.x')?.textContent), parseFloat(r.querySelector('td.y')?.textContent)]])));
}

function moved(a, b, min = 0.01) {
  return Object.keys(a).filter((k) => b[k] && Number.isFinite(a[k][0]) && Number.isFinite(b[k][0]) &&
    Math.hypot(a[k][0] - b[k][0], a[k][1] - b[k][1]) > min);
}

const cases = {
  // The live page loads without console errors and shows four robots that move; looked
  // at on a laptop screen and two projector sizes.
  async live(page) {
    await create_and_start('browser_pentagon');
    await page.goto(base + '/#/live');
    await until('the feed to connect', async () => (await page.textContent('#conn'))?.trim() === 'connected');
    await until('four robots in the panel', async () => (await page.$$('#robots tr[data-robot]')).length === 4);
    await until('the experiment to show as running', async () => (await page.textContent('#exp-status'))?.trim() === 'running');
    const first = await poses(page, '#robots');
    const later = await until('all four robots to move', async () => {
      const p = await poses(page, '#robots');
      return moved(first, p).length === 4 ? p : null;
    });
    log('moved:', JSON.stringify(first), '->', JSON.stringify(later));
    for (const [w, h] of [[1366, 768], [1920, 1080], [1024, 768]]) {
      await page.setViewportSize({ width: w, height: h });
      await page.waitForTimeout(300);  // let a few frames draw before the picture
      await page.screenshot({ path: path.join(artifacts, `live-${w}x${h}.png`) });
      const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
      check(overflow <= 1, `the page is ${overflow} px wider than a ${w} px screen`);
      const estop = await page.$('#estop');
      check(estop && await estop.isVisible(), `E-STOP not visible at ${w}x${h}`);
      const box = await estop.boundingBox();
      check(box && box.y >= 0 && box.y + box.height <= h && box.x >= 0 && box.x + box.width <= w,
        `E-STOP off screen at ${w}x${h}`);
    }
  },

  // Create, Start and Stop in the control view change the experiment on the server; a
  // bad value gets the server's validation message.
  async control(page) {
    await page.goto(base + '/#/control');
    await until('the scenario list', async () =>
      (await page.$$eval('#scenario-picker option', (o) => o.map((x) => x.value))).includes('file:browser_pentagon'));
    await page.selectOption('#scenario-picker', 'file:browser_pentagon');
    await until('the form to be valid', async () => (await page.textContent('#form-error'))?.trim() === '');
    const before = (await api('GET', '/api/experiments')).json.total;
    await page.click('#create');
    const id = await until('the experiment to be created', async () => {
      const l = (await api('GET', '/api/experiments')).json;
      return l.total === before + 1 ? l.experiments[0].id : null;
    });
    await until('all robots assigned', async () => (await experiment(id)).waiting_for?.length === 0);
    await until('the page to show it created', async () => (await page.textContent('#exp-id'))?.trim() === String(id));
    await page.click('#start');
    await until(`experiment ${id} running on the server`, async () => (await experiment(id)).status === 'running');
    await until('the page to show it running', async () => (await page.textContent('#exp-status'))?.trim() === 'running');
    await page.screenshot({ path: path.join(artifacts, 'control-running.png') });
    await page.click('#stop');
    const e = await until(`experiment ${id} stopped on the server`, async () => {
      const x = await experiment(id);
      return x.status === 'stopped' ? x : null;
    });
    log('stopped:', e.stop_reason);
    await until('the page to show it stopped', async () => (await page.textContent('#exp-status'))?.trim() === 'stopped');

    // A duration the server refuses: its message shows, next to the field and in the summary.
    const duration = await page.$('input[data-path="duration"]');
    check(duration, 'no duration field in the form (input[data-path="duration"])');
    await duration.fill('-5');
    await duration.dispatchEvent('input');
    await duration.dispatchEvent('change');
    const message = await until('the server\'s validation message', async () => (await page.textContent('#form-error'))?.trim());
    check(/duration/.test(message), `the message does not name the field: '${message}'`);
    const near = await page.$$eval('.field-error', (els) => els.map((e) => e.textContent.trim()).filter(Boolean));
    check(near.length >= 1, 'no message next to the field');
    await page.screenshot({ path: path.join(artifacts, 'control-invalid.png') });
  },

  // E-STOP (the Escape key) brings every robot to rest, as the server's API reports.
  async estop(page) {
    await create_and_start('browser_pentagon');
    await page.goto(base + '/#/live');
    await until('the feed to connect', async () => (await page.textContent('#conn'))?.trim() === 'connected');
    await until('robots moving', async () => {
      const r = (await api('GET', '/api/robots')).json;
      return r.length === 4 && r.every((x) => x.state && Math.abs(x.state.v) > 0.05);
    });
    await page.keyboard.press('Escape');
    const robots = await until('every robot at rest in E-STOP', async () => {
      const r = (await api('GET', '/api/robots')).json;
      return r.every((x) => x.state && x.state.mode === 'estopped' && Math.abs(x.state.v) < 1e-3 &&
        Math.abs(x.state.omega) < 1e-3) ? r : null;
    });
    log('at rest:', robots.map((r) => `${r.name} v=${r.state.v.toExponential(1)}`).join(' '));
    await until('the E-STOP banner', async () => (await page.$('#estop-banner'))?.isVisible());
    await page.screenshot({ path: path.join(artifacts, 'estop.png') });
  },

  // Without a token the live view still works (reading is open); Create then asks for
  // the token, says where it is, and creates once it is pasted.
  async notoken(page) {
    await page.goto(base + '/#/live');
    check(await page.evaluate(() => localStorage.getItem('testbed.token')) === null, 'a token is already stored');
    await until('the feed to connect', async () => (await page.textContent('#conn'))?.trim() === 'connected');
    await until('four robots in the panel', async () => (await page.$$('#robots tr[data-robot]')).length === 4);
    check(await page.$eval('#token-prompt', (el) => el.hidden), 'the token prompt shows before any change');
    await page.goto(base + '/#/control');
    await until('the scenario list', async () =>
      (await page.$$eval('#scenario-picker option', (o) => o.map((x) => x.value))).includes('file:browser_short'));
    await page.selectOption('#scenario-picker', 'file:browser_short');
    await until('the form to be valid', async () => (await page.textContent('#form-error'))?.trim() === '');
    await page.click('#create');
    await until('the token prompt', async () => (await page.$('#token-prompt'))?.isVisible());
    const text = (await page.textContent('#token-prompt-text')).trim();
    check(/testbed\.token/.test(text), `the prompt does not say where the token is: '${text}'`);
    await until('the refusal in the control view', async () => /token/i.test(await page.textContent('#action-msg')));
    check((await api('GET', '/api/experiments')).json.total === 0, 'an experiment was created without the token');
    await page.screenshot({ path: path.join(artifacts, 'token-prompt.png') });
    await page.fill('#token-input', token);
    await page.click('#token-save');
    await until('the prompt to close', async () => !(await page.$('#token-prompt').then((el) => el.isVisible())));
    check(await page.evaluate(() => localStorage.getItem('testbed.token')) === token, 'the token was not kept');
    await page.click('#create');
    await until('the experiment to be created', async () => (await api('GET', '/api/experiments')).json.total === 1);
  },

  // A finished experiment appears in the history; its replay slider moves the robots; the
  // comparison overlay draws two curves; the CSV download is the store's CSV.
  async history(page) {
    const a = await run_to_end('browser_short');
    const b = await run_to_end('browser_short');
    await page.goto(base + '/#/history');
    await until(`experiment ${b} in the history`, async () => (await page.$(`#history-list tr[data-id="${b}"]`)) !== null);
    await page.screenshot({ path: path.join(artifacts, 'history.png') });
    await page.click(`#history-list tr[data-id="${b}"]`);
    await until('the experiment page', async () => (await page.$('#experiment-view')) && page.url().endsWith(`#/experiment/${b}`));
    await until('the replay to load', async () => (await page.$$('#replay-robots tr[data-robot]')).length === 4);
    const slider = await page.$('#replay-slider');
    const max = parseFloat(await slider.getAttribute('max'));
    check(max > 1, `replay slider max ${max}`);
    const set = async (t) => {
      await slider.evaluate((el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', { bubbles: true })); }, t);
      await until(`the replay at t=${t}`, async () => parseFloat(await page.textContent('#replay-time')) === t ||
        Math.abs(parseFloat(await page.textContent('#replay-time')) - t) < 0.05);
      return poses(page, '#replay-robots');
    };
    const p0 = await set(0);
    const p1 = await set(Math.floor(max));
    check(moved(p0, p1).length === 4, `the slider did not move every robot: ${JSON.stringify(p0)} -> ${JSON.stringify(p1)}`);
    await page.screenshot({ path: path.join(artifacts, 'replay.png') });
    const href = await page.getAttribute('#csv-download', 'href');
    const csv = await api('GET', new URL(href, base).pathname + new URL(href, base).search);
    check(csv.status === 200 && /csv/.test(csv.type) && csv.text.split('\n').length > 10, `CSV download: ${csv.status} ${csv.type}`);
    await page.selectOption('#compare-select', String(a));
    await until('two curves in the comparison', async () => (await page.getAttribute('#compare-plot', 'data-series')) === '2');
    await page.locator('#compare-plot').scrollIntoViewIfNeeded();
    await page.screenshot({ path: path.join(artifacts, 'compare.png') });
  },
};

const name = args.case;
check(cases[name], `no case '${name}' (${Object.keys(cases).join(', ')})`);
rmSync(path.join(artifacts, `${name}-failed.png`), { force: true });  // from an earlier run
const browser = await chromium.launch({
  executablePath: '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--no-first-run', '--disable-quic'],
});
const problems = [];
let failed = null;
try {
  const page = await browser.newPage({ viewport: { width: 1366, height: 768 } });
  // Chromium logs the refused Create of the `notoken` case; nothing else may be refused.
  const expected = name === 'notoken' ? /status of 401 \(Unauthorized\)/ : null;
  page.on('console', (m) => {
    if ((m.type() === 'error' || m.type() === 'warning') && !(expected && expected.test(m.text())))
      problems.push(`console ${m.type()}: ${m.text()}`);
  });
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  page.on('requestfailed', (r) => problems.push(`request failed: ${r.url()} ${r.failure()?.errorText}`));
  try {
    if (name !== 'notoken') {
      // As a user opens the address testbed-server prints: the page keeps the token and
      // takes it out of the address bar.
      await page.goto(`${base}/#token=${token}`);
      await until('the token to leave the address', async () => !page.url().includes('token='));
      check(await page.evaluate(() => localStorage.getItem('testbed.token')) === token, 'the page did not keep the token');
    }
    await cases[name](page);
  } catch (e) {
    failed = e;
    await page.screenshot({ path: path.join(artifacts, `${name}-failed.png`) }).catch(() => {});
  }
} finally {
  await browser.close();
}
if (failed) {
  console.error(`[browser] ${name}: FAILED: ${failed instanceof Failure ? failed.message : failed.stack}`);
  // What the server said of the robots at the end, to tell a page problem from a robot one.
  const robots = await api('GET', '/api/robots').catch(() => null);
  for (const r of robots?.json ?? [])
    console.error(`[browser] robot ${r.name}: link ${r.link}, mode ${r.state?.mode}, v ${r.state?.v}, overruns ${r.state?.overruns}`);
  if (problems.length) console.error(problems.join('\n'));
  process.exit(1);
}
if (problems.length) {
  console.error(`[browser] ${name}: the page reported problems:\n${problems.join('\n')}`);
  process.exit(1);
}
log(`${name}: passed`);
