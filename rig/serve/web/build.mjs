// Builds the monitor page into one HTML file: src/main.js bundled (with uPlot) by esbuild, the
// CSS (ours + uPlot's) and the JS inlined, so the binary embeds a single asset and a report is a
// single file. Run by CMake: node build.mjs --src DIR --modules NODE_MODULES --out FILE
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';

const arg = (name) => {
  const i = process.argv.indexOf(name);
  if (i < 0 || i + 1 >= process.argv.length) throw new Error(`build.mjs: missing ${name}`);
  return process.argv[i + 1];
};
const src = path.resolve(arg('--src'));
const modules = path.resolve(arg('--modules'));
const out = path.resolve(arg('--out'));
const require = createRequire(path.join(modules, 'noop.js'));
const esbuild = require('esbuild');

const result = await esbuild.build({
  entryPoints: [path.join(src, 'main.js')],
  bundle: true,
  minify: true,
  format: 'iife',
  target: ['chrome100', 'firefox100'],
  nodePaths: [modules],
  write: false,
  logLevel: 'warning',
});
// Inline in <script>: "</script" inside the bundle would end the element.
const js = result.outputFiles[0].text.replace(/<\/script/gi, '<\\/script');
const css =
  fs.readFileSync(path.join(modules, 'uplot/dist/uPlot.min.css'), 'utf8') + '\n' +
  fs.readFileSync(path.join(src, 'style.css'), 'utf8');
const html = fs
  .readFileSync(path.join(src, 'index.html'), 'utf8')
  .replace('/*FOGRIG_CSS*/', () => css)
  .replace('/*FOGRIG_JS*/', () => js);
fs.mkdirSync(path.dirname(out), { recursive: true });
fs.writeFileSync(out + '.tmp', html);
fs.renameSync(out + '.tmp', out);
