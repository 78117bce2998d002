#!/usr/bin/env node
// Headless-browser driver for the viewer, used by tests/web/test_viewer.py.
//
//   node web/test/probe_viewer.mjs plan.json results.json
//
// plan.json:
//   { "base": "http://127.0.0.1:PORT", "viewport": [w, h], "timeout_ms": 30000,
//     "runs": [ { "path": "/web/?model=...&linear=1",
//                 "probes": [ { "id": "...", "point": [x,y,z],
//                               "camera": { "position": [...], "target": [...], "up": [...] },
//                               "source": "target" | "canvas" } ],
//                 "screenshot": "/abs/path.png" | null } ] }
//
// Writes results.json with, per run: the viewer info, the HUD text, each
// probe's result (rgb, pixel, hit) and every console message / page error.
// Exits 1 if any run had a console error, a page error, a failed request or
// a viewer that did not become ready; 2 on usage errors.
//
// Chromium: Debian's /usr/bin/chromium (override with $CHROMIUM) through
// playwright-core.  WebGL2 in headless mode runs on SwiftShader (ANGLE's
// Vulkan backend); --enable-unsafe-swiftshader opts in to it explicitly
// so Chromium does not warn about the automatic software fallback.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [ planFile, outFile ] = process.argv.slice( 2 );
if ( ! planFile || ! outFile ) {

	console.error( 'usage: node probe_viewer.mjs plan.json results.json' );
	process.exit( 2 );

}
const plan = JSON.parse( fs.readFileSync( planFile, 'utf8' ) );
const [ width, height ] = plan.viewport ?? [ 800, 600 ];
const timeout = plan.timeout_ms ?? 30000;

const userDataDir = fs.mkdtempSync( path.join( os.tmpdir(), 'photonbake-chromium-' ) );
const context = await chromium.launchPersistentContext( userDataDir, {
	executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
	headless: true,
	viewport: { width, height },
	deviceScaleFactor: 1,
	args: [
		'--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
		'--disable-background-networking', '--disable-component-update', '--disable-sync',
		'--use-angle=swiftshader', '--enable-unsafe-swiftshader',
	],
	timeout,
} );

const results = { browser: context.browser()?.version() ?? null, runs: [] };
let failed = false;

try {

	for ( const run of plan.runs ) {

		const page = await context.newPage();
		const t0 = Date.now();
		const log = { path: run.path, console: [], errors: [], failedRequests: [], abortedAfterResponse: [], probes: [] };
		page.on( 'console', ( m ) => {

			const entry = { type: m.type(), text: m.text() };
			log.console.push( entry );
			if ( m.type() === 'error' ) log.errors.push( `console.error: ${ m.text() }` );

		} );
		const pending = [];
		page.on( 'pageerror', ( e ) => log.errors.push( `pageerror: ${ e.message }` ) );
		page.on( 'requestfailed', ( r ) => pending.push( r.response().catch( () => null ).then( ( resp ) => {

			const what = `${ r.url() }: ${ r.failure()?.errorText } (${ r.resourceType() }, ${ Date.now() - t0 } ms)`;
			// Chromium reports some fetches as net::ERR_ABORTED after their body
			// was read to the end (seen with Cache-Control: no-store, see
			// playwright issue #42742): a request that got a 2xx/3xx response
			// and was only "aborted" is noted, not counted as an error.
			if ( resp && resp.status() < 400 && /ERR_ABORTED/.test( r.failure()?.errorText ?? '' ) ) log.abortedAfterResponse.push( what );
			else log.failedRequests.push( what );

		} ) ) );
		page.on( 'response', ( r ) => {

			if ( r.status() >= 400 ) log.errors.push( `HTTP ${ r.status() }: ${ r.url() }` );

		} );

		try {

			await page.goto( plan.base + run.path, { waitUntil: 'load', timeout } );
			await page.waitForFunction( () => window.viewer && window.viewer.ready, null, { timeout } );
			log.info = await page.evaluate( () => window.viewer.ready );
			log.hud = await page.locator( '#hud' ).innerText();
			log.webgl = await page.evaluate( () => {

				const gl = window.viewer.three.renderer.getContext();
				const dbg = gl.getExtension( 'WEBGL_debug_renderer_info' );
				return gl.getParameter( dbg ? dbg.UNMASKED_RENDERER_WEBGL : gl.RENDERER );

			} );
			for ( const p of run.probes ?? [] ) {

				const r = await page.evaluate( ( p ) => {

					const c = p.camera;
					if ( c ) window.viewer.setCamera( c.position, c.target, c.up );
					return window.viewer.probe( ...p.point, { source: p.source ?? 'target' } );

				}, p );
				log.probes.push( { id: p.id, ...r } );

			}
			if ( run.camera ) {

				await page.evaluate( ( c ) => window.viewer.setCamera( c.position, c.target, c.up ), run.camera );

			}
			if ( run.screenshot ) {

				fs.mkdirSync( path.dirname( run.screenshot ), { recursive: true } );
				await page.screenshot( { path: run.screenshot } );
				log.screenshot = run.screenshot;

			}

		} catch ( e ) {

			log.errors.push( `driver: ${ e.message }` );
			if ( run.screenshot && ! log.screenshot ) {

				await page.screenshot( { path: run.screenshot } ).catch( () => {} );
				log.screenshot = run.screenshot;

			}

		}
		await Promise.all( pending );
		if ( log.failedRequests.length ) log.errors.push( ...log.failedRequests.map( ( s ) => `request failed: ${ s }` ) );
		if ( log.errors.length ) failed = true;
		results.runs.push( log );
		await page.close();

	}

} finally {

	await context.close();
	fs.rmSync( userDataDir, { recursive: true, force: true } );

}

fs.writeFileSync( outFile, JSON.stringify( results, null, 2 ) );
for ( const r of results.runs ) {

	console.log( `${ r.path }: ${ r.probes.length } probes, ${ r.errors.length } errors` );
	for ( const e of r.errors ) console.log( `  ${ e }` );

}
process.exit( failed ? 1 : 0 );
