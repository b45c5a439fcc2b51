// The arena renderer: a canvas with a metric grid, pan (drag), zoom (wheel, buttons),
// "fit", the reference path and the robots drawn to scale. Used for the live arena, the
// replay of a past experiment and the scenario preview.
//
// World frame: REP-103, x forward / east, y left / north, theta counter-clockwise [rad].
// On screen, world y points up.
//
// A scene is
//   {
//     reference: {x: [...], y: [...]} | null,   the reference path pd(t)
//     reference_point: [x, y] | null,           pd at the current time (the virtual leader)
//     robots: [{
//       name, color,
//       x, y, theta,                            pose [m, m, rad] (null: not known yet)
//       l, r,                                   half wheel distance, wheel radius [m]
//       slot: {x, y, theta} | null,             the desired slot (drawn hollow)
//       leader_point: [x, y] | null,            the point its leader gives (dotted link)
//       trail: {x: [...], y: [...]} | null,     recent path
//       faded: bool,                            not part of the experiment (drawn pale)
//       ghost: bool,                            draw the body hollow (e.g. start poses)
//     }],
//   }

import { is_num } from './util.js';

const MIN_SPAN_M = 1.0;      // "fit" never zooms in further than this
const MIN_SCALE = 2;         // px per metre
const MAX_SCALE = 5000;
const GRID_MIN_PX = 70;      // minimum spacing of grid lines

export class Arena {
  /**
   * @param {HTMLCanvasElement} canvas  sized by CSS; its parent gets the zoom buttons
   * @param {object} [opts] {toolbar: true}
   */
  constructor(canvas, opts = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.scene = null;
    this.view = { cx: 0, cy: 0, scale: 60 }; // centre [m] and px per metre
    this.auto_fit = true;                     // follow the scene until the user pans/zooms
    this.css_w = 0;
    this.css_h = 0;
    this.dpr = 1;
    this.pending = false;
    this.drag = null;

    this._install_input();
    if (opts.toolbar !== false) this._install_toolbar();
    this.resize_observer = new ResizeObserver(() => this.request_draw());
    this.resize_observer.observe(canvas);
  }

  /** Replaces the scene and redraws (on the next animation frame). */
  set_scene(scene) {
    this.scene = scene;
    this.request_draw();
  }

  /** Back to following the scene: fit the reference path and the robots. */
  fit() {
    this.auto_fit = true;
    this.request_draw();
  }

  zoom(factor, sx = this.css_w / 2, sy = this.css_h / 2) {
    // Keep the world point under (sx, sy) in place.
    const [wx, wy] = this.to_world(sx, sy);
    const scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, this.view.scale * factor));
    this.view.scale = scale;
    this.view.cx = wx - (sx - this.css_w / 2) / scale;
    this.view.cy = wy + (sy - this.css_h / 2) / scale;
    this.auto_fit = false;
    this.request_draw();
  }

  to_screen(x, y) {
    const v = this.view;
    return [this.css_w / 2 + (x - v.cx) * v.scale, this.css_h / 2 - (y - v.cy) * v.scale];
  }

  to_world(sx, sy) {
    const v = this.view;
    return [v.cx + (sx - this.css_w / 2) / v.scale, v.cy - (sy - this.css_h / 2) / v.scale];
  }

  request_draw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.draw();
    });
  }

  _install_toolbar() {
    const parent = this.canvas.parentElement;
    const bar = document.createElement('div');
    bar.className = 'arena-tools';
    const button = (label, title, fn) => {
      const b = document.createElement('button');
      b.type = 'button';
      b.textContent = label;
      b.title = title;
      b.addEventListener('click', fn);
      bar.append(b);
      return b;
    };
    button('+', 'Zoom in', () => this.zoom(1.4));
    button('−', 'Zoom out', () => this.zoom(1 / 1.4));
    button('fit', 'Fit the reference path and the robots (double-click)', () => this.fit());
    parent.append(bar);
  }

  _install_input() {
    const c = this.canvas;
    c.addEventListener('pointerdown', (ev) => {
      if (ev.button !== 0) return;
      this.drag = { id: ev.pointerId, x: ev.clientX, y: ev.clientY };
      c.setPointerCapture(ev.pointerId);
      c.classList.add('dragging');
    });
    c.addEventListener('pointermove', (ev) => {
      if (!this.drag || ev.pointerId !== this.drag.id) return;
      const dx = ev.clientX - this.drag.x, dy = ev.clientY - this.drag.y;
      if (dx === 0 && dy === 0) return;
      this.drag.x = ev.clientX;
      this.drag.y = ev.clientY;
      this.view.cx -= dx / this.view.scale;
      this.view.cy += dy / this.view.scale;
      this.auto_fit = false;
      this.request_draw();
    });
    const end = (ev) => {
      if (!this.drag || ev.pointerId !== this.drag.id) return;
      this.drag = null;
      c.classList.remove('dragging');
    };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
    c.addEventListener('wheel', (ev) => {
      ev.preventDefault();
      const unit = ev.deltaMode === 1 ? 16 : ev.deltaMode === 2 ? 400 : 1;
      const rect = c.getBoundingClientRect();
      this.zoom(Math.exp(-ev.deltaY * unit * 0.0015), ev.clientX - rect.left, ev.clientY - rect.top);
    }, { passive: false });
    c.addEventListener('dblclick', () => this.fit());
  }

  /** Bounds [xmin, ymin, xmax, ymax] of what "fit" shows, or null. */
  _scene_bounds() {
    const s = this.scene;
    if (!s) return null;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    const add = (x, y, pad = 0) => {
      if (!is_num(x) || !is_num(y)) return;
      x0 = Math.min(x0, x - pad); x1 = Math.max(x1, x + pad);
      y0 = Math.min(y0, y - pad); y1 = Math.max(y1, y + pad);
    };
    if (s.reference && s.reference.x) {
      for (let i = 0; i < s.reference.x.length; i++) add(s.reference.x[i], s.reference.y[i]);
    }
    for (const r of s.robots || []) {
      if (r.faded) continue;
      add(r.x, r.y, (r.l || 0) + (r.r || 0));
      if (r.slot) add(r.slot.x, r.slot.y, r.l || 0);
    }
    if (!Number.isFinite(x0)) return null;
    return [x0, y0, x1, y1];
  }

  _fit_view() {
    const b = this._scene_bounds();
    if (!b || this.css_w <= 0 || this.css_h <= 0) return;
    const [x0, y0, x1, y1] = b;
    const w = Math.max(MIN_SPAN_M, x1 - x0), hgt = Math.max(MIN_SPAN_M, y1 - y0);
    // 8 % margin on each side, plus room for the grid labels.
    const scale = Math.min((this.css_w - 40) / (w * 1.16), (this.css_h - 30) / (hgt * 1.16));
    this.view.scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, scale));
    this.view.cx = (x0 + x1) / 2;
    this.view.cy = (y0 + y1) / 2;
  }

  /** Matches the backing store to the CSS size times devicePixelRatio. */
  _resize() {
    const c = this.canvas;
    const w = c.clientWidth, hgt = c.clientHeight;
    const dpr = window.devicePixelRatio || 1;
    if (w === this.css_w && hgt === this.css_h && dpr === this.dpr) return;
    this.css_w = w;
    this.css_h = hgt;
    this.dpr = dpr;
    c.width = Math.max(1, Math.round(w * dpr));
    c.height = Math.max(1, Math.round(hgt * dpr));
  }

  draw() {
    this._resize();
    if (this.css_w === 0 || this.css_h === 0) return; // hidden
    if (this.auto_fit) this._fit_view();
    const ctx = this.ctx;
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.clearRect(0, 0, this.css_w, this.css_h);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, this.css_w, this.css_h);
    this._draw_grid(ctx);
    const s = this.scene;
    if (!s) return;
    const robots = s.robots || [];
    for (const r of robots) this._draw_trail(ctx, r);
    if (s.reference) this._draw_reference(ctx, s.reference);
    for (const r of robots) this._draw_link(ctx, r);
    if (s.reference_point) this._draw_virtual_leader(ctx, s.reference_point);
    for (const r of robots) if (r.slot) this._draw_body(ctx, r, r.slot, 'slot');
    for (const r of robots) if (is_num(r.x) && is_num(r.y)) this._draw_body(ctx, r, r, r.ghost ? 'ghost' : 'body');
    for (const r of robots) this._draw_label(ctx, r);
  }

  _draw_grid(ctx) {
    const scale = this.view.scale;
    // Grid step: 1, 2 or 5 × 10^k metres, at least GRID_MIN_PX apart.
    const raw = GRID_MIN_PX / scale;
    const mag = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((v) => v >= raw);
    const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    const [wx0, wy1] = this.to_world(0, 0);
    const [wx1, wy0] = this.to_world(this.css_w, this.css_h);
    ctx.lineWidth = 1;
    ctx.font = '12px system-ui, sans-serif';
    ctx.fillStyle = '#4a5563';
    // Minor lines at a fifth of the step.
    const minor = step / 5;
    if (minor * scale >= 12) {
      ctx.strokeStyle = '#f1f3f6';
      ctx.beginPath();
      for (let x = Math.ceil(wx0 / minor) * minor; x <= wx1; x += minor) {
        const [sx] = this.to_screen(x, 0);
        ctx.moveTo(Math.round(sx) + 0.5, 0); ctx.lineTo(Math.round(sx) + 0.5, this.css_h);
      }
      for (let y = Math.ceil(wy0 / minor) * minor; y <= wy1; y += minor) {
        const [, sy] = this.to_screen(0, y);
        ctx.moveTo(0, Math.round(sy) + 0.5); ctx.lineTo(this.css_w, Math.round(sy) + 0.5);
      }
      ctx.stroke();
    }
    ctx.strokeStyle = '#dde2ea';
    ctx.beginPath();
    for (let x = Math.ceil(wx0 / step) * step; x <= wx1; x += step) {
      const [sx] = this.to_screen(x, 0);
      ctx.moveTo(Math.round(sx) + 0.5, 0); ctx.lineTo(Math.round(sx) + 0.5, this.css_h);
    }
    for (let y = Math.ceil(wy0 / step) * step; y <= wy1; y += step) {
      const [, sy] = this.to_screen(0, y);
      ctx.moveTo(0, Math.round(sy) + 0.5); ctx.lineTo(this.css_w, Math.round(sy) + 0.5);
    }
    ctx.stroke();
    // The axes x = 0 and y = 0.
    ctx.strokeStyle = '#9aa5b4';
    ctx.beginPath();
    const [ox, oy] = this.to_screen(0, 0);
    if (ox >= 0 && ox <= this.css_w) { ctx.moveTo(Math.round(ox) + 0.5, 0); ctx.lineTo(Math.round(ox) + 0.5, this.css_h); }
    if (oy >= 0 && oy <= this.css_h) { ctx.moveTo(0, Math.round(oy) + 0.5); ctx.lineTo(this.css_w, Math.round(oy) + 0.5); }
    ctx.stroke();
    // Labels in metres: x along the bottom edge, y along the left edge.
    const label = (v) => `${(Math.abs(v) < step / 1000 ? 0 : v).toFixed(decimals)}`;
    // (Beside their line, not across it.)
    ctx.textBaseline = 'bottom';
    ctx.textAlign = 'left';
    for (let x = Math.ceil(wx0 / step) * step; x <= wx1; x += step) {
      const [sx] = this.to_screen(x, 0);
      if (sx < 40 || sx > this.css_w - 60) continue;
      this._halo_text(ctx, label(x), sx + 3, this.css_h - 3);
    }
    ctx.textAlign = 'left';
    ctx.textBaseline = 'bottom';
    for (let y = Math.ceil(wy0 / step) * step; y <= wy1; y += step) {
      const [, sy] = this.to_screen(0, y);
      if (sy < 30 || sy > this.css_h - 24) continue;
      this._halo_text(ctx, label(y), 4, sy - 2);
    }
    ctx.textAlign = 'right';
    ctx.textBaseline = 'bottom';
    this._halo_text(ctx, 'x [m] →', this.css_w - 6, this.css_h - 16);
    ctx.textAlign = 'left';
    ctx.textBaseline = 'top';
    this._halo_text(ctx, '↑ y [m]', 4, 4);
    ctx.textAlign = 'right';
    this._halo_text(ctx, `grid ${label(step)} m`, this.css_w - 6, 44);
  }

  _halo_text(ctx, text, x, y) {
    ctx.save();
    ctx.lineWidth = 3;
    ctx.strokeStyle = 'rgba(255,255,255,0.9)';
    ctx.strokeText(text, x, y);
    ctx.restore();
    ctx.fillText(text, x, y);
  }

  _polyline(ctx, xs, ys) {
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i < xs.length; i++) {
      if (!is_num(xs[i]) || !is_num(ys[i])) { pen = false; continue; }
      const [sx, sy] = this.to_screen(xs[i], ys[i]);
      if (pen) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy);
      pen = true;
    }
    ctx.stroke();
  }

  _draw_reference(ctx, ref) {
    if (!ref.x || ref.x.length < 2) return;
    // Solid: a path traced more than once (a lemniscate over two periods) would fill a
    // dash pattern's gaps with the second lap's dashes anyway.
    ctx.save();
    ctx.strokeStyle = '#7a8594';
    ctx.lineWidth = 2;
    ctx.lineJoin = 'round';
    this._polyline(ctx, ref.x, ref.y);
    ctx.restore();
  }

  _draw_virtual_leader(ctx, p) {
    if (!is_num(p[0]) || !is_num(p[1])) return;
    const [sx, sy] = this.to_screen(p[0], p[1]);
    ctx.save();
    ctx.fillStyle = '#303846';
    ctx.beginPath();
    ctx.moveTo(sx, sy - 6); ctx.lineTo(sx + 6, sy); ctx.lineTo(sx, sy + 6); ctx.lineTo(sx - 6, sy);
    ctx.closePath();
    ctx.fill();
    ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.textBaseline = 'middle';
    this._halo_text(ctx, 'pd', sx + 9, sy);
    ctx.restore();
  }

  _draw_trail(ctx, r) {
    const t = r.trail;
    if (!t || !t.x || t.x.length < 2) return;
    ctx.save();
    ctx.strokeStyle = r.color;
    ctx.globalAlpha = r.faded ? 0.25 : 0.65;
    ctx.lineWidth = 2;
    ctx.lineJoin = 'round';
    this._polyline(ctx, t.x, t.y);
    ctx.restore();
  }

  _draw_link(ctx, r) {
    const p = r.leader_point;
    if (!p || !is_num(p[0]) || !is_num(p[1]) || !is_num(r.x) || !is_num(r.y)) return;
    const [ax, ay] = this.to_screen(r.x, r.y);
    const [bx, by] = this.to_screen(p[0], p[1]);
    ctx.save();
    ctx.strokeStyle = r.color;
    ctx.lineWidth = 1.5;
    ctx.setLineDash([2, 4]);
    ctx.beginPath();
    ctx.moveTo(ax, ay);
    ctx.lineTo(bx, by);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.arc(bx, by, 3, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.restore();
  }

  /**
   * The robot to scale: a chassis between the wheels (2·l apart, centres at y = ±l), the
   * two wheels (length 2·r), a heading arrow. `kind`: 'body' (filled), 'ghost' (hollow,
   * solid line) or 'slot' (hollow, dashed: the desired slot).
   */
  _draw_body(ctx, r, pose, kind) {
    if (!is_num(pose.x) || !is_num(pose.y)) return;
    const theta = is_num(pose.theta) ? pose.theta : 0;
    const l = r.l > 0 ? r.l : 0.2, wr = r.r > 0 ? r.r : 0.1;
    const s = this.view.scale;
    const [sx, sy] = this.to_screen(pose.x, pose.y);
    if (sx < -200 || sy < -200 || sx > this.css_w + 200 || sy > this.css_h + 200) return;
    ctx.save();
    ctx.globalAlpha = r.faded ? 0.35 : 1;
    ctx.translate(sx, sy);
    ctx.scale(s, -s);        // metres, y up
    ctx.rotate(theta);       // body frame: x forward, y left
    const px = 1 / s;        // one screen pixel in metres
    const ww = Math.min(Math.max(0.35 * wr, 0.02), 0.5 * l); // wheel width
    const hl = Math.max(1.2 * wr, 0.75 * l);                  // chassis half length
    const hw = l - ww / 2 - 0.004;                            // chassis half width
    ctx.lineJoin = 'round';
    if (kind === 'slot') ctx.setLineDash([5 * px, 3 * px]);
    // Chassis.
    ctx.beginPath();
    ctx.rect(-hl, -hw, 2 * hl, 2 * hw);
    if (kind === 'body') {
      ctx.fillStyle = hex_alpha(r.color, 0.28);
      ctx.fill();
    }
    ctx.strokeStyle = r.color;
    ctx.lineWidth = (kind === 'body' ? 2 : 1.5) * px;
    ctx.stroke();
    // Wheels.
    for (const side of [-1, 1]) {
      ctx.beginPath();
      ctx.rect(-wr, side * l - ww / 2, 2 * wr, ww);
      if (kind === 'body') {
        ctx.fillStyle = '#1d232c';
        ctx.fill();
      } else {
        ctx.strokeStyle = r.color;
        ctx.stroke();
      }
    }
    // Heading arrow from the axle centre to the front.
    ctx.beginPath();
    ctx.moveTo(0, 0);
    ctx.lineTo(hl * 0.92, 0);
    ctx.strokeStyle = kind === 'body' ? '#1d232c' : r.color;
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(hl, 0);
    ctx.lineTo(hl - 0.45 * hl, 0.4 * hw);
    ctx.lineTo(hl - 0.45 * hl, -0.4 * hw);
    ctx.closePath();
    if (kind === 'body') {
      ctx.fillStyle = r.color;
      ctx.fill();
    } else {
      ctx.stroke();
    }
    ctx.restore();
    // Far zoomed out, a robot is a few pixels: mark it so it stays visible.
    if (kind === 'body' && l * s < 5) {
      ctx.save();
      ctx.fillStyle = r.color;
      ctx.globalAlpha = r.faded ? 0.35 : 1;
      ctx.beginPath();
      ctx.arc(sx, sy, 4, 0, 2 * Math.PI);
      ctx.fill();
      ctx.strokeStyle = r.color;
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(sx + 10 * Math.cos(theta), sy - 10 * Math.sin(theta));
      ctx.stroke();
      ctx.restore();
    }
  }

  _draw_label(ctx, r) {
    if (!is_num(r.x) || !is_num(r.y) || !r.name) return;
    const [sx, sy] = this.to_screen(r.x, r.y);
    const off = Math.max(8, ((r.l || 0.2) + 0.02) * this.view.scale);
    ctx.save();
    ctx.globalAlpha = r.faded ? 0.5 : 1;
    ctx.font = 'bold 13px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.textBaseline = 'bottom';
    ctx.fillStyle = r.color;
    this._halo_text(ctx, r.name, sx + off * 0.75, sy - off * 0.75);
    ctx.restore();
  }
}

/** '#rrggbb' with an alpha, as rgba(). */
export function hex_alpha(hex, a) {
  const m = /^#([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex);
  if (!m) return hex;
  return `rgba(${parseInt(m[1], 16)}, ${parseInt(m[2], 16)}, ${parseInt(m[3], 16)}, ${a})`;
}
