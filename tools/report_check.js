// Open a Snakemake report in headless Chromium (Debian's `chromium`, or CHROMIUM), walk every category down to
// each result, open it (the eye button), screenshot it and count images that did not load.
// Usage: node tools/report_check.js results/report.html /tmp/shot   -> /tmp/shot_00.png (home), _01.png, ...
// Exits 1 when an image did not load, the page raised an error, or no result was found.
const puppeteer = require('puppeteer-core');
const sleep = ms => new Promise(r => setTimeout(r, ms));
// the report is a single-page app: after a load or a click, wait until its page stops changing (no fixed sleeps)
const settle = async (page, quietMs = 150, timeoutMs = 10000) => {
  const start = Date.now();
  let last = -1, quietSince = Date.now();
  while (Date.now() - start < timeoutMs) {
    const now = await page.evaluate(() => document.body.innerHTML.length +
      [...document.querySelectorAll('img')].filter(i => !i.complete).length * 1e9);
    if (now !== last) { last = now; quietSince = Date.now(); }
    else if (Date.now() - quietSince >= quietMs) return;
    await sleep(30);
  }
};
(async () => {
  const [report, prefix] = process.argv.slice(2);
  const nodePath = require('path');
  // a fresh profile, and nothing that reaches the network (no updates, sync or QUIC): CI has no network
  const profile = require('fs').mkdtempSync(nodePath.join(require('os').tmpdir(), 'report-check-'));
  const browser = await puppeteer.launch({executablePath: process.env.CHROMIUM || '/usr/bin/chromium', headless: true,
                                          userDataDir: profile,
                                          args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
                                                 '--disable-quic', '--no-first-run', '--disable-background-networking',
                                                 '--disable-component-update', '--disable-sync']});
  const page = await browser.newPage();
  await page.setViewport({width: 1400, height: 1000});
  const errors = [];
  page.on('pageerror', e => errors.push(e.message));
  page.on('requestfailed', r => errors.push('request failed ' + r.url().slice(0, 80)));
  const open = async path => {
    await page.goto('file://' + nodePath.resolve(report), {waitUntil: 'load'});
    await settle(page);
    for (const step of path) {
      const handles = await page.$$('xpath/.//*[normalize-space(text())="' + step + '"]');
      if (!handles.length) throw new Error('no menu entry ' + step);
      await handles[0].click();
      await settle(page);
    }
  };
  const folders = async () => page.$$eval('ul li a span', els => [...new Set(els.map(e => e.textContent.trim()).filter(t => t))]);
  let shots = 0, viewed = 0, broken = 0;
  const visit = async path => {
    await open(path);
    const eyes = await page.$$('a[iconname="eye"]');
    if (eyes.length) {
      for (let i = 0; i < eyes.length; i++) {
        // the category's list stays beside an opened result; reload only when it did not
        let rows = await page.$$('a[iconname="eye"]');
        if (rows.length !== eyes.length) {
          await open(path);
          rows = await page.$$('a[iconname="eye"]');
        }
        const label = await rows[i].evaluate(e => e.closest('tr').textContent.trim());
        await rows[i].click();
        await settle(page, 300);
        const state = await page.evaluate(() => {
          const imgs = [...document.querySelectorAll('img')].filter(i => i.src.startsWith('data:image/png'));
          const frames = [...document.querySelectorAll('iframe')];
          return {png: imgs.length, loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
                  iframes: frames.length, caption: document.body.innerText.slice(0, 2000)};
        });
        viewed += 1;
        const bad = state.png - state.loaded;
        broken += bad;
        const file = `${prefix}_${String(++shots).padStart(2, '0')}.png`;
        await page.screenshot({path: file});
        console.log(`${path.join(' > ')} > ${label}: ${state.loaded}/${state.png} png images loaded, ${state.iframes} iframes -> ${file}`);
      }
      return;
    }
    for (const folder of await folders()) {
      if (!path.includes(folder) && !['Workflow', 'Statistics', 'About'].includes(folder)) await visit([...path, folder]);
    }
  };
  await open([]);
  await page.screenshot({path: `${prefix}_00.png`});
  await visit([]);
  console.log(`viewed ${viewed} results, ${broken} images failed to load, page errors: ${JSON.stringify(errors)}`);
  await browser.close();
  require('fs').rmSync(profile, {recursive: true, force: true});
  process.exit(broken || errors.length || !viewed ? 1 : 0);
})();
