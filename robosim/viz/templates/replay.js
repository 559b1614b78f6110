"use strict";
// robosim replay page: decodes the inline payload (robosim/viz/html.py), draws the frames, and
// recomputes a clicked cell's fusions exactly from the recorded readings with the same formulas
// as robosim.evidence.grid (_model, beam_masses) and robosim.evidence.kernels (the rules' twins,
// finish).
(function () {
  const ERRORS = [];
  window.__replayErrors = ERRORS;
  function showError(msg) {
    ERRORS.push(String(msg));
    const box = document.getElementById("errors");
    if (box) { box.hidden = false; box.textContent = "Script error: " + ERRORS.join("; "); }
  }
  window.addEventListener("error", (e) => showError(e.message || e));
  window.addEventListener("unhandledrejection", (e) => showError(e.reason));

  const P = JSON.parse(document.getElementById("replay-data").textContent);
  const M = P.meta;
  const G = M.grid, MD = M.model;
  const NX = G.nx, NY = G.ny, NC = NX * NY, CS = G.cs, S = M.n_sonars, Q = M.quant;
  const RULES = M.rules;
  const RULE_NAMES = { dsmh: "DSmH", dempster: "Dempster", pcr5: "PCR5", logodds: "log-odds" };

  async function inflate(b64) {
    const str = atob(b64), bin = new Uint8Array(str.length);  // a plain loop: Uint8Array.from's iterator is slower
    for (let i = 0; i < str.length; i++) bin[i] = str.charCodeAt(i);
    const ds = new DecompressionStream("deflate");
    return await new Response(new Blob([bin]).stream().pipeThrough(ds)).arrayBuffer();
  }
  const CELLT = M.cell_dtype === "u16" ? Uint16Array : Uint32Array;

  // --- exact formulas (ports of the compiled kernels; keep the same operations in order) -------
  const TINY = 1e-200, L_MAX = 13.815510557964274, P_MIN = 0.02, P_MAX = 0.98;
  const PL_LO = 1.0 / (1.0 + Math.exp(L_MAX)), PL_HI = 1.0 - PL_LO;
  const RULE_ID = { dsmh: 0, dempster: 1, pcr5: 2, logodds: 3 };
  function frac(num, den) { return den > 0.0 ? num / den : 0.0; }
  function fuse(ae, ao, au, be, bo, bu, rule) {
    let me, mo, mu;
    if (rule === 0) {
      me = ae * (be + bu) + au * be;
      mo = ao * (bo + bu) + au * bo;
      mu = au * bu + ae * bo + ao * be;
    } else if (rule === 1) {
      const norm = 1.0 - (ae * bo + ao * be);
      if (norm <= 0.0) { me = 0.0; mo = 0.0; mu = 1.0; } else {
        me = (ae * (be + bu) + au * be) / norm;
        mo = (ao * (bo + bu) + au * bo) / norm;
        mu = au * bu / norm;
      }
    } else if (rule === 2) {
      me = ae * (be + bu) + au * be + frac(ae * ae * bo, ae + bo) + frac(be * be * ao, be + ao);
      mo = ao * (bo + bu) + au * bo + frac(ao * ao * be, ao + be) + frac(bo * bo * ae, bo + ae);
      mu = au * bu;
    } else {
      const pa = Math.min(Math.max(ao + 0.5 * au, PL_LO), PL_HI);
      const pb = Math.min(Math.max(bo + 0.5 * bu, P_MIN), P_MAX);
      const num = pa * pb;
      const p = Math.min(Math.max(num / (num + (1.0 - pa) * (1.0 - pb)), PL_LO), PL_HI);
      me = Math.max(1.0 - 2.0 * p, 0.0);
      mo = Math.max(2.0 * p - 1.0, 0.0);
      mu = 1.0 - me - mo;
    }
    me = me >= TINY ? me : 0.0; mo = mo >= TINY ? mo : 0.0; mu = mu >= TINY ? mu : 0.0;
    const s = me + mo + mu;
    return [me / s, mo / s, mu / s];
  }
  function sq(x) { return x * x; }
  // The inverse model at cell (i, j) for one reading: masses and how they came about.
  function sensor(i, j, ox, oy, th, r, kappa, kappaNE) {
    const eps = MD.eps, maxR = MD.max_range, half = MD.half, literal = MD.literal;
    const h = 0.5 * CS;
    const noEcho = !(r < maxR);
    const kap = noEcho ? kappaNE : kappa;
    let lo, hi;
    if (noEcho) { lo = maxR - eps; hi = maxR; } else { lo = r - eps; hi = r + eps; }
    const lo2 = lo > 0.0 ? lo * lo : 0.0;
    const invLo2 = lo2 > 0.0 ? 1.0 / lo2 : 0.0;
    const invEps = 1.0 / eps;
    const shift = literal ? 0.50 : h;
    const y0 = G.y_min + i * CS;
    const dy = y0 + h - oy;
    const dx = G.x_min + j * CS + h - ox;
    const d2 = dx * dx + dy * dy;
    const empty = d2 < lo2;
    let me = empty ? 1.0 - d2 * invLo2 : 0.0;
    const d = Math.sqrt(d2);
    const s = d - shift;
    const band = 1.0 - sq((d - r) * invEps);
    const tailLit = 1.0 - sq((d - 0.25 - lo) * invEps);
    const tail = 1.0 - sq((s - lo) * (0.5 * invEps));
    const beyond = s < lo ? 1.0 : (s <= hi ? (literal ? tailLit : tail) : 0.0);
    let mo = empty ? 0.0 : ((lo <= d && d <= hi) ? band : (d > hi ? beyond : 0.0));
    mo = noEcho ? 0.0 : mo;
    me = kap * Math.min(Math.max(me, 0.0), 1.0);
    mo = kap * Math.min(Math.max(mo, 0.0), 1.0);
    const ux = Math.cos(th), uy = Math.sin(th);
    const dist = Math.max(Math.sqrt(dx * dx + dy * dy), 1e-12);
    const cosT = Math.min(1.0, Math.max(-1.0, (dx * ux + dy * uy) / dist));
    const ang = Math.acos(cosT);
    let w = 1.0;
    if (MD.angw) {
      w = Math.max(0.0, 1.0 - sq(2.0 * ang / (2.0 * half)));
      me = me * w; mo = mo * w;
    }
    let zone;
    if (noEcho) zone = empty ? "no echo: empty (d < R\u2098\u2090\u2093 \u2212 \u03b5)" : "no echo: beyond";
    else if (empty) zone = "empty: d < r \u2212 \u03b5";
    else if (lo <= d && d <= hi) zone = "occupied band: |d \u2212 r| \u2264 \u03b5";
    else if (d > hi) zone = s < lo ? "beyond r + \u03b5; cell spans the band" :
      (s <= hi ? "beyond r + \u03b5; near edge in band" : "beyond the band");
    else zone = "in front of the band (r \u2212 \u03b5 \u2264 0)";
    return { me: me, mo: mo, mu: 1.0 - me - mo, d: d, ang: ang, zone: zone, noEcho: noEcho,
             kap: kap, w: w };
  }
  window.__replayFormulas = { fuse: fuse, sensor: sensor };

  // --- colours -----------------------------------------------------------------------------------
  const EMPTY = [255, 255, 255], OBST = [112, 16, 20], UNK = [172, 172, 172];
  function mix(a, b, t) { return [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]; }
  const SEQ = { mE: [20, 110, 160], mO: OBST, mU: [70, 70, 70], conflict: [110, 0, 150] };
  const ERR = { ok_e: [255, 255, 255], ok_o: [120, 120, 120], ff: [230, 0, 0], fo: [255, 150, 0],
                ue: [150, 60, 200], und: [215, 215, 215], unobs: [238, 238, 238] };
  const TRUTH_C = [[255, 255, 255], [30, 30, 30], [200, 200, 200]];
  const DEC_C = [EMPTY, OBST, UNK];
  function cellColour(layer, e, o, u, k, dec, truth) {
    switch (layer) {
      case "belief": return [e * 255 + o * 112 + u * 172, e * 255 + o * 16 + u * 172, e * 255 + o * 20 + u * 172];
      case "decision": return DEC_C[dec];
      case "mE": return mix([255, 255, 255], SEQ.mE, e);
      case "mO": return mix([255, 255, 255], SEQ.mO, o);
      case "mU": return mix([255, 255, 255], SEQ.mU, u);
      case "conflict": return mix([255, 255, 255], SEQ.conflict, k);
      case "betp": { const p = o + 0.5 * u;
        return p < 0.5 ? mix([30, 90, 200], [255, 255, 255], p * 2) : mix([255, 255, 255], [200, 20, 20], p * 2 - 1); }
      case "truth": return TRUTH_C[truth];
      case "errors":
        if (truth === 2) return dec === 0 ? ERR.ue : ERR.unobs;
        if (dec === 2) return ERR.und;
        if (truth === 1) return dec === 0 ? ERR.ff : ERR.ok_o;
        return dec === 1 ? ERR.fo : ERR.ok_e;
    }
    return [255, 0, 255];
  }
  function css(c) { return "rgb(" + Math.round(c[0]) + "," + Math.round(c[1]) + "," + Math.round(c[2]) + ")"; }
  function bar(stops) { return "linear-gradient(to right," + stops.map(css).join(",") + ")"; }
  function sw(c, text) { return '<span class="sw" style="background:' + css(c) + '"></span>' + text; }
  const LEGENDS = {
    belief: () => '<div class="title">Belief: shade = strength of belief</div>' +
      '<div class="bar" style="background:' + bar([EMPTY, UNK, OBST]) + '"></div>' +
      '<div class="ticks"><span>sure empty (m_E = 1)</span><span>no idea (m_U = 1)</span><span>sure obstacle (m_O = 1)</span></div>' +
      "<p>Each cell's colour is m_E &times; white + m_O &times; dark red + m_U &times; grey: " +
      "the paler or darker, the stronger the belief.</p>",
    decision: () => '<div class="title">Decisions (the largest mass wins)</div><div>' + sw(EMPTY, "empty") +
      sw(OBST, "obstacle") + sw(UNK, "unknown") + "</div><p>The paper's three states: a cell is empty when m_E " +
      "is the largest of its three masses, an obstacle when m_O is, otherwise unknown.</p>",
    mE: () => seqLegend("m_E, mass on \u201cempty\u201d", SEQ.mE),
    mO: () => seqLegend("m_O, mass on \u201cobstacle\u201d", SEQ.mO),
    mU: () => seqLegend("m_U, mass on ignorance (E \u222a O)", SEQ.mU),
    conflict: () => seqLegend("conflict K = aE\u00b7bO + aO\u00b7bE of the cell's last fusion", SEQ.conflict) +
      "<p>How much the cell's belief and the last reading that changed it disagreed. DSmH moves K to " +
      "ignorance, Dempster renormalises it away, PCR5 gives it back to E and O.</p>",
    betp: () => '<div class="title">BetP(O) = m_O + m_U / 2</div><div class="bar" style="background:' +
      bar([[30, 90, 200], [255, 255, 255], [200, 20, 20]]) + '"></div><div class="ticks"><span>0</span><span>0.5</span><span>1</span></div>' +
      "<p>The probability of an obstacle when ignorance is split evenly.</p>",
    truth: () => '<div class="title">Ground truth of each cell</div><div>' + sw(TRUTH_C[0], "free") +
      sw(TRUTH_C[1], "occupied (a wall overlaps it)") + sw(TRUTH_C[2], "unobservable") +
      "</div><p>Unobservable: free, but no sonar could reach it from where the robot can stand.</p>",
    errors: () => '<div class="title">The map against the truth</div><div>' + sw(ERR.ff, "false free (wall decided empty)") +
      sw(ERR.fo, "false obstacle") + "</div><div>" + sw(ERR.ue, "unobservable decided empty") + sw(ERR.ok_e, "right: empty") +
      sw(ERR.ok_o, "right: obstacle") + sw(ERR.und, "undecided") + "</div>",
  };
  LEGENDS.cost = () => '<div class="title">The planner\u2019s cost-to-go to the goal (cells of empty travel)</div>' +
    '<div class="bar" style="background:' + bar([[255, 236, 110], [20, 40, 130]]) + '"></div><div class="ticks"><span>0 (goal)</span><span id="cost-max">the largest this step</span></div>' +
    "<div>" + sw([60, 60, 60], "unreachable") + "</div><p>The field the run's planner followed (it steers where the cost falls fastest). " +
    "It belongs to the run's rule (" + M.run_rule + "); other rules' maps are left blank.</p>";
  // A changing world's layers (robosim/viz/html_adapt.py): the conflict layers K_EO, K_OE, the
  // moving label over the decisions, and the cells the movers hold (the truth).
  const AD = { keo: [215, 110, 0], koe: [0, 130, 130], moving: [200, 0, 200], movers: [70, 0, 120] };
  const AQ = M.adaptive ? M.adaptive.quant : 1;
  const ADAPT_COLOUR = {
    keo: (cur, c) => mix([255, 255, 255], AD.keo, Math.min(1, cur.keo[c] / AQ)),
    koe: (cur, c) => mix([255, 255, 255], AD.koe, Math.min(1, cur.koe[c] / AQ)),
    moving: (cur, c) => (cur.mov[c] ? AD.moving : DEC_C[cur.dec[c]]),
    movers: (cur, c) => (cur.mv[c] ? AD.movers : [255, 255, 255]),
  };
  LEGENDS.keo = () => seqLegend("K_EO: remembered conflict “was empty, now echoes” (something arrived)", AD.keo) +
    "<p>The largest a_E·b_O of the cell's recent fusions, halving every " + (M.adaptive ? M.adaptive.half_life_s : "") + " s.</p>";
  LEGENDS.koe = () => seqLegend("K_OE: remembered conflict “was an obstacle, now a beam passes” (something left)", AD.koe) +
    "<p>The largest a_O·b_E of the cell's recent fusions, halving every " + (M.adaptive ? M.adaptive.half_life_s : "") + " s.</p>";
  LEGENDS.moving = () => '<div class="title">Labels: the decisions and “moving”</div><div>' + sw(EMPTY, "empty") +
    sw(OBST, "obstacle") + sw(UNK, "unknown") + sw(AD.moving, "moving") + "</div><p>Moving: max(K_EO, K_OE) ≥ " +
    (M.adaptive ? M.adaptive.threshold : "") + ", a cell something recently entered or left.</p>";
  LEGENDS.movers = () => '<div class="title">The truth: cells a mover holds at this step</div><div>' +
    sw(AD.movers, "a mover's centre-covered cell") + "</div><p>A cell is held when its centre lies inside a mover.</p>";
  function seqLegend(title, c) {
    return '<div class="title">' + title + '</div><div class="bar" style="background:' +
      bar([[255, 255, 255], c]) + '"></div><div class="ticks"><span>0</span><span>0.5</span><span>1</span></div>';
  }

  // --- state ---------------------------------------------------------------------------------------
  const D = {};
  const state = { f: 0, playing: false, layer: "belief", sel: null, views: [] };
  const fmt = (x) => (Number.isFinite(x) ? x.toFixed(4) : String(x));

  async function load() {
    const B = P.blobs;
    D.frames = new Uint32Array(await inflate(B.frames));
    D.robot = new Float32Array(await inflate(B.robot));
    D.estimated = B.estimated ? new Float32Array(await inflate(B.estimated)) : null;
    D.beamPoses = new Float32Array(await inflate(B.beam_poses));
    D.beamRanges = new Float32Array(await inflate(B.beam_ranges));
    if (B.movers) D.movers = new Float32Array(await inflate(B.movers));
    if (B.scan_poses) {  // the laser's world pose and ranges (-1: no return) at each frame
      D.scanPoses = new Float32Array(await inflate(B.scan_poses));
      D.scanRanges = new Float32Array(await inflate(B.scan_ranges));
    }
    if (B.robots) D.robots = new Float32Array(await inflate(B.robots));
    D.rules = [];
    if (M.kind === "laser_log") { await loadLaserLog(B); return; }
    for (let i = 0; i < RULES.length; i++) {
      D.rules.push({
        off: new Uint32Array(await inflate(B["r" + i + "_off"])),
        cell: new CELLT(await inflate(B["r" + i + "_cell"])),
        q: new Uint16Array(await inflate(B["r" + i + "_q"])),
        dec: new Uint8Array(await inflate(B["r" + i + "_dec"])),
      });
    }
    for (let i = 0; i < RULES.length; i++) {
      if (!B["r" + i + "_ad_off"]) continue;
      D.rules[i].ad = { off: new Uint32Array(await inflate(B["r" + i + "_ad_off"])),
                        cell: new CELLT(await inflate(B["r" + i + "_ad_cell"])),
                        q: new Uint8Array(await inflate(B["r" + i + "_ad_q"])) };
    }
    if (B.mv_off) {
      D.mv = { off: new Uint32Array(await inflate(B.mv_off)), cell: new CELLT(await inflate(B.mv_cell)),
               q: new Uint8Array(await inflate(B.mv_q)) };
    }
    if (B.cost_off) {
      D.cost = { off: new Uint32Array(await inflate(B.cost_off)), cell: new CELLT(await inflate(B.cost_cell)),
                 q: new Uint16Array(await inflate(B.cost_q)) };
    }
    if (M.exact) {
      D.sonar = new Float64Array(await inflate(B.sonar));
      D.ranges = new Float64Array(await inflate(B.ranges)).map((r) => (r < 0 ? Infinity : r));
      D.cells = new CELLT(await inflate(B.cells));
      D.cellsOff = new Uint32Array(await inflate(B.cells_off));
    }
  }

  // A laser log's page (robosim.logs.laser_replay): key frames with cells delta-coded and
  // m_E, m_O as uint8 (m_U the rest), the truth as a blob, and every beam of every scan.
  async function loadLaserLog(B) {
    // Cell deltas: a byte each, 255 standing for the next of the uint32 escapes.
    const off = new Uint32Array(await inflate(B.r0_off)), dcell = new Uint8Array(await inflate(B.r0_dcell));
    const big = new Uint32Array(await inflate(B.r0_dcell_big));
    const e = new Uint8Array(await inflate(B.r0_e)), o = new Uint8Array(await inflate(B.r0_o));
    const cell = new Uint32Array(dcell.length), q = new Uint16Array(4 * dcell.length);
    let nb = 0;
    for (let g = 0; g + 1 < off.length; g++) {
      let c = 0;
      for (let x = off[g]; x < off[g + 1]; x++) { c += dcell[x] === 255 ? big[nb++] : dcell[x]; cell[x] = c; }
    }
    for (let x = 0; x < e.length; x++) { q[4 * x] = e[x]; q[4 * x + 1] = o[x]; q[4 * x + 2] = Math.max(0, Q - e[x] - o[x]); }
    D.rules.push({ off: off, cell: cell, q: q, dec: new Uint8Array(await inflate(B.r0_dec)) });
    M.truth = new Uint8Array(await inflate(B.truth));
    if (M.laser_exact) {
      D.lposes = new Float64Array(await inflate(B.lposes));
      // Ranges: integer codes of M.range_unit (m) delta-coded along each scan, the largest code
      // no return; or float64 (unit 0), -1 no return.
      const raw = await inflate(B.lcodes), nb = M.laser.angles.length;
      if (M.range_unit === 0) D.lranges = new Float64Array(raw).map((r) => (r < 0 ? Infinity : r));
      else {
        const codes = M.range_bits === 16 ? new Uint16Array(raw) : new Uint32Array(raw);
        const mod = 2 ** M.range_bits, none = mod - 1, perM = Math.round(1.0 / M.range_unit);
        D.lranges = new Float64Array(codes.length);
        for (let k = 0; k < codes.length; k += nb) {
          let c = 0;
          for (let b = 0; b < nb; b++) { c = (c + codes[k + b]) % mod; D.lranges[k + b] = c === none ? Infinity : c / perM; }
        }
      }
    }
  }

  // --- the laser's inverse model for one cell (the twin of robosim.evidence.laser_model's
  // update_rays: the same crossings by the same arithmetic, the cell of a piece from its
  // midpoint). The pieces of the ray from (ox, oy) at angle a with range r that lie in cell
  // (i, j), each with its masses; the walk stops at limR (the map's limit clipped to the grid,
  // robosim.logs.mapping.within_grid: beyond it the grid has no cell).
  function laserPieces(i, j, ox, oy, a, r, limR) {
    const LM = M.laser_model, eps = LM.eps, x0 = G.x_min, y0 = G.y_min;
    const noEcho = !(r < LM.max_range);
    const out = [];
    if (noEcho && LM.free_ne === 0.0) return out;
    const reach = noEcho ? limR : Math.min(r + eps, limR);
    const dx = Math.cos(a), dy = Math.sin(a);
    // Cheap rejection: the cell's centre farther from the ray's line than its half diagonal.
    const vx = x0 + (j + 0.5) * CS - ox, vy = y0 + (i + 0.5) * CS - oy;
    const along = vx * dx + vy * dy;
    if (Math.abs(vx * dy - vy * dx) > 0.75 * CS || along < -CS || along > reach + CS) return out;
    const sx = dx > 0.0 ? 1 : -1, sy = dy > 0.0 ? 1 : -1;
    let kx = 0, ky = 0;
    if (dx !== 0.0) { const end = ox + reach * dx; kx = dx > 0.0 ? Math.floor((Math.min(ox, end) - x0) / CS) : Math.floor((Math.max(ox, end) - x0) / CS) + 1; }
    if (dy !== 0.0) { const end = oy + reach * dy; ky = dy > 0.0 ? Math.floor((Math.min(oy, end) - y0) / CS) : Math.floor((Math.max(oy, end) - y0) / CS) + 1; }
    let tx = dx === 0.0 ? Infinity : (x0 + kx * CS - ox) / dx;
    let ty = dy === 0.0 ? Infinity : (y0 + ky * CS - oy) / dy;
    while (tx <= 0.0) { kx += sx; tx = (x0 + kx * CS - ox) / dx; }
    while (ty <= 0.0) { ky += sy; ty = (y0 + ky * CS - oy) / dy; }
    let t = 0.0;
    const stop = along + 2.0 * CS;  // no piece of the cell lies farther along the ray
    while (t < reach && t <= stop) {
      const tn = Math.min(tx, ty, reach);
      if (tn > t) {
        const tm = 0.5 * (t + tn);
        if (Math.floor((ox + tm * dx - x0) / CS) === j && Math.floor((oy + tm * dy - y0) / CS) === i) {
          let be, bo, zone;
          if (noEcho) { be = LM.free_ne; bo = 0.0; zone = "no return: crossed, empty mass discounted"; }
          else if (tn < r - eps) { be = LM.free; bo = 0.0; zone = "crossed before r \u2212 \u03b5: empty"; }
          else { be = 0.0; bo = LM.occ; zone = "within \u03b5 of the return: obstacle"; }
          if (be !== 0.0 || bo !== 0.0) out.push({ t0: t, t1: tn, be: be, bo: bo, zone: zone, noEcho: noEcho });
        }
      }
      if (tn === tx) { kx += sx; tx = (x0 + kx * CS - ox) / dx; }
      if (tn === ty) { ky += sy; ty = (y0 + ky * CS - oy) / dy; }
      t = tn;
    }
    return out;
  }
  // The scan's walk limit (within_grid's: the farthest grid corner or return, plus a cell).
  function laserLimit(ox, oy, k) {
    const nb = M.laser.angles.length, LM = M.laser_model;
    let far = Math.hypot(Math.max(ox - G.x_min, G.x_min + NX * CS - ox), Math.max(oy - G.y_min, G.y_min + NY * CS - oy));
    for (let b = 0; b < nb; b++) { const r = D.lranges[k * nb + b]; if (r < LM.max_range && r > far) far = r; }
    return Math.min(LM.max_range, far + CS);
  }
  // Every fusion of cell (row, col) over the whole log, beam by beam, in order (computed once
  // per selected cell: stepping the timeline reuses them).
  let laserCache = null;
  function laserFusions(row, col) {
    if (laserCache && laserCache.row === row && laserCache.col === col) return laserCache.list;
    const rid = RULE_ID[RULES[0]], nb = M.laser.angles.length, A = M.laser.angles;
    let m = [0.0, 0.0, 1.0];
    const list = [];
    for (let k = 0; k < M.n_readings; k++) {
      const ox = D.lposes[3 * k], oy = D.lposes[3 * k + 1], th = D.lposes[3 * k + 2];
      const lim = laserLimit(ox, oy, k);
      for (let b = 0; b < nb; b++) {
        const r = D.lranges[k * nb + b];
        for (const p of laserPieces(row, col, ox, oy, th + A[b], r, lim)) {
          const prev = m;
          m = fuse(prev[0], prev[1], prev[2], p.be, p.bo, 1.0 - p.be - p.bo, rid);
          list.push({ k: k, b: b, r: r, p: p, K: prev[0] * p.bo + prev[1] * p.be, prev: prev, after: m });
        }
      }
    }
    laserCache = { row: row, col: col, list: list };
    return list;
  }
  // The fusions of cell (row, col) from the first scan to scan kEnd; those of the scans after
  // kFrom as steps, the masses before them in "before".
  function exactLaserCell(row, col, kFrom, kEnd) {
    const all = laserFusions(row, col);
    let before = null, after = [0.0, 0.0, 1.0], lastK = -1, n = 0;
    const steps = [];
    for (const f of all) {
      if (f.k > kEnd) break;
      n++;
      if (f.k > kFrom) { if (before === null) before = f.prev; steps.push(f); } else lastK = f.k;
      after = f.after;
    }
    return { before: before || after, after: after, steps: steps, lastK: lastK, n: n };
  }
  window.__replayLaser = { pieces: laserPieces, limit: laserLimit };

  // Cell state per rule at the current frame, rebuilt from the change stream.
  function makeCur() {
    return { f: -1, e: new Uint16Array(NC), o: new Uint16Array(NC), u: new Uint16Array(NC).fill(Q),
             k: new Uint16Array(NC), dec: new Uint8Array(NC).fill(2),
             cost: new Uint16Array(NC).fill(M.cost_inf || 65535),
             keo: new Uint8Array(NC), koe: new Uint8Array(NC), mov: new Uint8Array(NC), mv: new Uint8Array(NC) };
  }
  function advanceTo(cur, R, f) {
    if (f < cur.f) { Object.assign(cur, makeCur()); }
    for (let g = cur.f + 1; g <= f; g++) {
      for (let x = R.off[g]; x < R.off[g + 1]; x++) {
        const c = R.cell[x];
        cur.e[c] = R.q[4 * x]; cur.o[c] = R.q[4 * x + 1]; cur.u[c] = R.q[4 * x + 2];
        cur.k[c] = R.q[4 * x + 3]; cur.dec[c] = R.dec[x];
      }
      if (D.cost) for (let x = D.cost.off[g]; x < D.cost.off[g + 1]; x++) cur.cost[D.cost.cell[x]] = D.cost.q[x];
      const A = R.ad;
      if (A) for (let x = A.off[g]; x < A.off[g + 1]; x++) {
        const c = A.cell[x]; cur.keo[c] = A.q[3 * x]; cur.koe[c] = A.q[3 * x + 1]; cur.mov[c] = A.q[3 * x + 2];
      }
      if (D.mv) for (let x = D.mv.off[g]; x < D.mv.off[g + 1]; x++) cur.mv[D.mv.cell[x]] = D.mv.q[x];
    }
    cur.f = f;
  }

  // --- drawing -----------------------------------------------------------------------------------
  function makeView(i, width) {
    const wrap = document.createElement("div");
    wrap.className = "view";
    const title = document.createElement("h2");
    title.textContent = "rule: " + (RULE_NAMES[RULES[i]] || RULES[i]);
    const cv = document.createElement("canvas");
    const [aw, ah] = M.arena_m;
    const [ox, oy] = M.arena_origin_m || [0, 0];  // the arena's lower-left corner (m)
    const pad = 6;
    const scale = (width - 2 * pad) / aw;
    cv.width = width; cv.height = Math.round(ah * scale + 2 * pad);
    cv.id = "map-" + i;
    cv.setAttribute("aria-label", "map under " + RULES[i] + "; click a cell");
    const sub = document.createElement("p");
    sub.className = "sub";
    wrap.append(title, cv, sub);
    document.getElementById("views").append(wrap);
    const v = { i: i, cv: cv, ctx: cv.getContext("2d"), scale: scale, pad: pad, ox: ox, oy: oy, cur: makeCur(), sub: sub };
    v.toPx = (x, y) => [pad + (x - ox) * scale, cv.height - pad - (y - oy) * scale];
    v.toWorld = (px, py) => [ox + (px - pad) / scale, oy + (cv.height - pad - py) / scale];
    cv.addEventListener("click", (ev) => {
      const rect = cv.getBoundingClientRect();
      const px = (ev.clientX - rect.left) * (cv.width / rect.width);
      const py = (ev.clientY - rect.top) * (cv.height / rect.height);
      const [x, y] = v.toWorld(px, py);
      const col = Math.floor((x - G.x_min) / CS), row = Math.floor((y - G.y_min) / CS);
      if (row >= 0 && row < NY && col >= 0 && col < NX) select(row, col);
    });
    return v;
  }

  function drawView(v) {
    const ctx = v.ctx, cur = v.cur, f = state.f;
    advanceTo(cur, D.rules[v.i], f);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, v.cv.width, v.cv.height);
    const img = ctx.createImageData(v.cv.width, v.cv.height);
    const px = img.data;
    // Cells: each pixel's cell (exact edges), coloured by the layer.
    const cols = new Int32Array(v.cv.width).fill(-1), rows = new Int32Array(v.cv.height).fill(-1);
    for (let x = 0; x < v.cv.width; x++) {
      const wx = v.ox + (x + 0.5 - v.pad) / v.scale; const c = Math.floor((wx - G.x_min) / CS);
      if (wx >= v.ox && wx <= v.ox + M.arena_m[0] && c >= 0 && c < NX) cols[x] = c;
    }
    for (let y = 0; y < v.cv.height; y++) {
      const wy = v.oy + (v.cv.height - v.pad - (y + 0.5)) / v.scale; const r = Math.floor((wy - G.y_min) / CS);
      if (wy >= v.oy && wy <= v.oy + M.arena_m[1] && r >= 0 && r < NY) rows[y] = r;
    }
    const colour = new Array(NC);
    if (state.layer === "cost") {
      // The run's planner field: only meaningful on the view of the run's own rule.
      let mx = 0;
      for (let c = 0; c < NC; c++) if (cur.cost[c] !== M.cost_inf) mx = Math.max(mx, cur.cost[c]);
      const own = RULES[v.i] === M.run_rule;
      for (let c = 0; c < NC; c++) {
        const q = cur.cost[c];
        colour[c] = !own ? [235, 235, 235] : (q === M.cost_inf ? [60, 60, 60] : mix([255, 236, 110], [20, 40, 130], mx > 0 ? q / mx : 0));
      }
      state.costMax = mx / (M.cost_scale || 10);
    } else if (ADAPT_COLOUR[state.layer]) {
      for (let c = 0; c < NC; c++) colour[c] = ADAPT_COLOUR[state.layer](cur, c);
    } else for (let c = 0; c < NC; c++) {
      colour[c] = cellColour(state.layer, cur.e[c] / Q, cur.o[c] / Q, cur.u[c] / Q, cur.k[c] / Q, cur.dec[c], M.truth[c]);
    }
    for (let y = 0; y < v.cv.height; y++) {
      const r = rows[y]; if (r < 0) continue;
      for (let x = 0; x < v.cv.width; x++) {
        const c = cols[x]; if (c < 0) continue;
        const col = colour[r * NX + c]; const p = 4 * (y * v.cv.width + x);
        px[p] = col[0]; px[p + 1] = col[1]; px[p + 2] = col[2]; px[p + 3] = 255;
      }
    }
    ctx.putImageData(img, 0, 0);
    // Cell lines when cells are big enough to see them.
    if (CS * v.scale >= 6) {
      ctx.strokeStyle = "rgba(120,120,120,0.45)"; ctx.lineWidth = 1; ctx.beginPath();
      for (let c = 0; c <= NX; c++) { const [x0, y0] = v.toPx(G.x_min + c * CS, G.y_min); const [, y1] = v.toPx(0, Math.min(G.y_min + NY * CS, v.oy + M.arena_m[1])); ctx.moveTo(Math.round(x0) + 0.5, y0); ctx.lineTo(Math.round(x0) + 0.5, y1); }
      for (let r = 0; r <= NY; r++) { const [x0, y0] = v.toPx(G.x_min, G.y_min + r * CS); const [x1] = v.toPx(Math.min(G.x_min + NX * CS, v.ox + M.arena_m[0]), 0); ctx.moveTo(x0, Math.round(y0) + 0.5); ctx.lineTo(x1, Math.round(y0) + 0.5); }
      ctx.stroke();
    }
    ctx.strokeStyle = "#3c3c3c"; ctx.lineWidth = 1;
    const [ax0, ay0] = v.toPx(v.ox, v.oy + M.arena_m[1]);
    ctx.strokeRect(ax0, ay0, M.arena_m[0] * v.scale, M.arena_m[1] * v.scale);
    const k = D.frames[f];
    if (document.getElementById("show-beams").checked) drawBeams(v, f);
    if (D.scanPoses && document.getElementById("show-scan").checked) drawScan(v, f);
    if (document.getElementById("show-walls").checked) {
      ctx.strokeStyle = "rgb(24,64,208)"; ctx.lineWidth = 2.5; ctx.lineCap = "round";
      for (const w of M.walls) {
        const [x0, y0] = v.toPx(w[0], w[1]), [x1, y1] = v.toPx(w[2], w[3]);
        ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
      }
    }
    if (document.getElementById("show-path").checked) {
      ctx.strokeStyle = "rgb(0,150,64)"; ctx.lineWidth = 2; ctx.beginPath();
      for (let j = 0; j <= k; j++) { const [x, y] = v.toPx(D.robot[3 * j], D.robot[3 * j + 1]); if (j) ctx.lineTo(x, y); else ctx.moveTo(x, y); }
      ctx.stroke();
      if (D.estimated) {  // the path the robot believed it drove (its odometry)
        ctx.strokeStyle = "rgb(170,0,255)"; ctx.lineWidth = 1; ctx.beginPath();
        for (let j = 0; j <= k; j++) { const [x, y] = v.toPx(D.estimated[3 * j], D.estimated[3 * j + 1]); if (j) ctx.lineTo(x, y); else ctx.moveTo(x, y); }
        ctx.stroke();
      }
    }
    const rad = Math.max(3, 0.12 * v.scale);
    const [sx, sy] = v.toPx(M.start[0], M.start[1]);
    ctx.fillStyle = "rgb(0,120,0)"; ctx.beginPath(); ctx.arc(sx, sy, rad, 0, 2 * Math.PI); ctx.fill();
    if (M.goal) {
      const [gx, gy] = v.toPx(M.goal[0], M.goal[1]);
      ctx.strokeStyle = "rgb(208,0,176)"; ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(gx, gy, 1.4 * rad, 0, 2 * Math.PI); ctx.stroke();
    }
    if (D.movers) {  // the movers at this frame's reading: discs, or boxes along their heading
      ctx.fillStyle = "rgb(140,40,160)";
      const nm = M.movers.length;
      for (let i = 0; i < nm; i++) {
        const o = 3 * (f * nm + i), [mx, my] = v.toPx(D.movers[o], D.movers[o + 1]), mh = D.movers[o + 2];
        const [r, len, wid] = M.movers[i];
        ctx.beginPath();
        if (r > 0) ctx.arc(mx, my, r * v.scale, 0, 2 * Math.PI);
        else {
          const c = Math.cos(mh), s = Math.sin(mh), hl = 0.5 * len * v.scale, hw = 0.5 * wid * v.scale;
          for (const [a, b] of [[hl, -hw], [hl, hw], [-hl, hw], [-hl, -hw]]) ctx.lineTo(mx + a * c - b * s, my - (a * s + b * c));
          ctx.closePath();
        }
        ctx.fill();
      }
    }
    if (D.robots) {  // the further robots (robots:): path to this reading, goal, body
      const nr = M.robots.length;
      for (let i = 0; i < nr; i++) {
        const at = (j) => v.toPx(D.robots[3 * (j * nr + i)], D.robots[3 * (j * nr + i) + 1]);
        if (document.getElementById("show-path").checked) {
          ctx.strokeStyle = "rgb(120,200,190)"; ctx.lineWidth = 1; ctx.beginPath();
          for (let j = 0; j <= k; j++) { const [x, y] = at(j); if (j) ctx.lineTo(x, y); else ctx.moveTo(x, y); }
          ctx.stroke();
        }
        const [ogx, ogy] = v.toPx(M.robots[i][0], M.robots[i][1]);
        ctx.strokeStyle = "rgb(0,168,168)"; ctx.lineWidth = 1; ctx.beginPath(); ctx.arc(ogx, ogy, 1.4 * rad, 0, 2 * Math.PI); ctx.stroke();
        const [ox, oy] = at(k), oh = D.robots[3 * (k * nr + i) + 2];
        ctx.fillStyle = "rgb(0,168,168)"; ctx.strokeStyle = "#000";
        ctx.beginPath(); ctx.arc(ox, oy, 0.25 * v.scale, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
        ctx.beginPath(); ctx.moveTo(ox, oy); ctx.lineTo(ox + 0.25 * v.scale * Math.cos(oh), oy - 0.25 * v.scale * Math.sin(oh)); ctx.lineWidth = 2; ctx.stroke();
      }
    }
    // The robot: a disc of the Pioneer's size (about 0.25 m radius) with its heading.
    const [rx, ry] = v.toPx(D.robot[3 * k], D.robot[3 * k + 1]); const th = D.robot[3 * k + 2];
    ctx.fillStyle = "rgb(255,160,0)"; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.arc(rx, ry, 0.25 * v.scale, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(rx, ry); ctx.lineTo(rx + 0.25 * v.scale * Math.cos(th), ry - 0.25 * v.scale * Math.sin(th)); ctx.lineWidth = 2; ctx.stroke();
    if (state.sel) {
      const [r, c] = state.sel;
      const [x0, y0] = v.toPx(G.x_min + c * CS, G.y_min + (r + 1) * CS);
      ctx.strokeStyle = "#000"; ctx.lineWidth = 3; ctx.strokeRect(x0, y0, CS * v.scale, CS * v.scale);
      ctx.strokeStyle = "#ff0"; ctx.lineWidth = 1; ctx.strokeRect(x0, y0, CS * v.scale, CS * v.scale);
    }
    const counts = [0, 0, 0];
    for (let c = 0; c < NC; c++) counts[cur.dec[c]]++;
    v.sub.textContent = counts[0] + " empty, " + counts[1] + " obstacle, " + counts[2] + " unknown cells";
  }

  // The laser's scan at frame f: each beam a ray to its return (a dot there); a beam with no
  // return dashed out to the range, when no-echo readings are shown.
  function drawScan(v, f) {
    const ctx = v.ctx, L = M.laser, nb = L.angles.length, maxR = L.range_max;
    const noecho = document.getElementById("show-noecho").checked;
    const ox = D.scanPoses[3 * f], oy = D.scanPoses[3 * f + 1], th = D.scanPoses[3 * f + 2];
    const [cx, cy] = v.toPx(ox, oy);
    const hits = [];
    ctx.lineWidth = 1;
    for (let b = 0; b < nb; b++) {
      const r = D.scanRanges[f * nb + b], a = th + L.angles[b];
      const echo = r >= 0 && r < maxR, rr = echo ? r : maxR;
      const [x, y] = v.toPx(ox + rr * Math.cos(a), oy + rr * Math.sin(a));
      if (echo) hits.push([x, y]);
      else if (!noecho) continue;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(x, y);
      if (echo) { ctx.strokeStyle = "rgba(220,20,60,0.25)"; ctx.stroke(); }
      else { ctx.setLineDash([2, 4]); ctx.strokeStyle = "rgba(90,90,90,0.3)"; ctx.stroke(); ctx.setLineDash([]); }
    }
    ctx.fillStyle = "rgb(220,20,60)";
    for (const [x, y] of hits) ctx.fillRect(x - 1.5, y - 1.5, 3, 3);
  }

  function drawBeams(v, f) {
    const ctx = v.ctx, half = MD.half, maxR = MD.max_range;
    const noecho = document.getElementById("show-noecho").checked;
    for (let j = 0; j < S; j++) {
      const b = 3 * (f * S + j);
      const ox = D.beamPoses[b], oy = D.beamPoses[b + 1], th = D.beamPoses[b + 2];
      const r = D.beamRanges[f * S + j];
      const echo = r >= 0 && r < maxR;
      const rr = echo ? r : maxR;
      const [cx, cy] = v.toPx(ox, oy);
      // Canvas y points down: angles are mirrored.
      ctx.beginPath(); ctx.moveTo(cx, cy);
      ctx.arc(cx, cy, rr * v.scale, -th - half, -th + half);
      ctx.closePath();
      if (echo) {
        ctx.fillStyle = "rgba(0,150,200,0.18)"; ctx.fill();
        ctx.strokeStyle = "rgba(0,104,136,0.5)"; ctx.lineWidth = 1; ctx.stroke();
        ctx.beginPath(); ctx.arc(cx, cy, rr * v.scale, -th - half, -th + half);
        ctx.strokeStyle = "rgb(0,104,136)"; ctx.lineWidth = 3; ctx.stroke();
      } else if (noecho) {
        ctx.setLineDash([3, 4]); ctx.strokeStyle = "rgba(90,90,90,0.55)"; ctx.lineWidth = 1; ctx.stroke();
        ctx.setLineDash([]);
      }
    }
  }

  // --- the cell panel ----------------------------------------------------------------------------
  const FORMULA = {
    dsmh: "DSmH (E \u2229 O = \u2205, conflict to ignorance):\n  m_E = aE(bE + bU) + aU\u00b7bE\n  m_O = aO(bO + bU) + aU\u00b7bO\n  m_U = aU\u00b7bU + K,   K = aE\u00b7bO + aO\u00b7bE",
    dempster: "Dempster (conflict normalised away):\n  K = aE\u00b7bO + aO\u00b7bE\n  m_E = (aE(bE + bU) + aU\u00b7bE) / (1 \u2212 K)\n  m_O = (aO(bO + bU) + aU\u00b7bO) / (1 \u2212 K)\n  m_U = aU\u00b7bU / (1 \u2212 K)",
    pcr5: "PCR5 (each partial conflict back to E and O in proportion):\n  m_E = aE(bE + bU) + aU\u00b7bE + aE\u00b2bO/(aE + bO) + bE\u00b2aO/(bE + aO)\n  m_O = aO(bO + bU) + aU\u00b7bO + aO\u00b2bE/(aO + bE) + bO\u00b2aE/(bO + aE)\n  m_U = aU\u00b7bU",
    logodds: "log-odds (Bayes on BetP):\n  pa = aO + aU/2,  pb = clamp(bO + bU/2, 0.02, 0.98)\n  p = pa\u00b7pb / (pa\u00b7pb + (1 \u2212 pa)(1 \u2212 pb))\n  m_E = max(1 \u2212 2p, 0), m_O = max(2p \u2212 1, 0), m_U = the rest",
  };
  const TRUTH_NAME = ["free", "occupied", "unobservable"];
  const DEC_NAME = ["empty", "obstacle", "unknown"];

  // Every reading (k, sonar) that changed cell c, in order (from the recorded per-reading cells).
  function hitsOf(c) {
    const out = [];
    const cells = D.cells, off = D.cellsOff;
    let rid = 0;
    for (let x = 0; x < cells.length; x++) {
      if (cells[x] !== c) continue;
      while (off[rid + 1] <= x) rid++;
      out.push(rid);
    }
    return out;
  }

  // The exact fusions of cell (row, col) under rule ri up to reading kEnd: masses before the
  // reading kEnd and each fusion of reading kEnd.
  function exactCell(row, col, ri, kEnd, hits) {
    const rule = RULES[ri], rid = RULE_ID[rule];
    const kap = MD.kappa[rule], kapNE = MD.kappa_ne[rule];
    let m = [0.0, 0.0, 1.0], before = null, lastK = -1;
    const steps = [];
    for (const h of hits) {
      const k = Math.floor(h / S), j = h % S;
      if (k > kEnd) break;
      const b = 3 * h;
      const r = D.ranges[h];
      const sm = sensor(row, col, D.sonar[b], D.sonar[b + 1], D.sonar[b + 2], r, kap, kapNE);
      if (sm.me === 0.0 && sm.mo === 0.0) continue;  // a vacuous mass leaves the cell untouched
      if (k === kEnd && before === null) before = m.slice();
      const prev = m;
      m = fuse(prev[0], prev[1], prev[2], sm.me, sm.mo, 1.0 - sm.me - sm.mo, rid);
      if (k === kEnd) steps.push({ j: j, r: r, sm: sm, K: prev[0] * sm.mo + prev[1] * sm.me, prev: prev, after: m });
      else lastK = k;
    }
    return { before: before || m, after: m, steps: steps, lastK: lastK };
  }

  function numCell(x, key) { return '<td data-key="' + key + '" data-val="' + x + '">' + fmt(x) + "</td>"; }
  function triple(m, key) { return numCell(m[0], key + "-e") + numCell(m[1], key + "-o") + numCell(m[2], key + "-u"); }

  function historyCanvas(ri, c) {
    const R = D.rules[ri], F = M.n_frames;
    const e = new Float32Array(F), o = new Float32Array(F), u = new Float32Array(F);
    let ce = 0, co = 0, cu = 1; let x = 0;
    for (let g = 0; g < F; g++) {
      for (x = R.off[g]; x < R.off[g + 1]; x++) {
        if (R.cell[x] === c) { ce = R.q[4 * x] / Q; co = R.q[4 * x + 1] / Q; cu = R.q[4 * x + 2] / Q; }
      }
      e[g] = ce; o[g] = co; u[g] = cu;
    }
    const cv = document.createElement("canvas");
    cv.width = 360; cv.height = 110; cv.className = "history";
    const ctx = cv.getContext("2d");
    const L = 30, T = 6, W = cv.width - L - 6, H = cv.height - T - 18;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, cv.width, cv.height);
    ctx.strokeStyle = "#999"; ctx.strokeRect(L, T, W, H);
    ctx.fillStyle = "#333"; ctx.font = "10px sans-serif";
    ctx.fillText("1", L - 10, T + 8); ctx.fillText("0", L - 10, T + H);
    const tEnd = D.frames[F - 1] * M.dt_s;
    ctx.fillText("0 s", L, cv.height - 4); ctx.fillText(tEnd.toFixed(1) + " s", L + W - 30, cv.height - 4);
    const X = (g) => L + (F > 1 ? (g / (F - 1)) * W : 0), Y = (v) => T + (1 - v) * H;
    for (const [arr, col] of [[u, "rgb(120,120,120)"], [e, "rgb(20,110,160)"], [o, "rgb(170,20,30)"]]) {
      ctx.strokeStyle = col; ctx.lineWidth = 1.5; ctx.beginPath();
      for (let g = 0; g < F; g++) { if (g) ctx.lineTo(X(g), Y(arr[g])); else ctx.moveTo(X(g), Y(arr[g])); }
      ctx.stroke();
    }
    ctx.strokeStyle = "#000"; ctx.setLineDash([2, 2]); ctx.beginPath();
    ctx.moveTo(X(state.f), T); ctx.lineTo(X(state.f), T + H); ctx.stroke(); ctx.setLineDash([]);
    cv.addEventListener("click", (ev) => {
      const rect = cv.getBoundingClientRect();
      const px = (ev.clientX - rect.left) * (cv.width / rect.width);
      const g = Math.round(((px - L) / W) * (F - 1));
      if (g >= 0 && g < F) go(g);
    });
    return cv;
  }

  function renderCell() {
    const box = document.getElementById("cell");
    if (!state.sel) return;
    const [row, col] = state.sel, c = row * NX + col;
    const k = D.frames[state.f];
    const cx = G.x_min + (col + 0.5) * CS, cy = G.y_min + (row + 0.5) * CS;
    let html = "<h3>Cell row " + row + ", column " + col + '</h3><p class="note">centre (' + cx.toFixed(2) + ", " +
      cy.toFixed(2) + ") m, side " + CS + " m; truth: <b>" + TRUTH_NAME[M.truth[c]] + "</b>. Step " + k +
      " (t = " + (k * M.dt_s).toFixed(1) + ' s). <span class="nav"><button id="prev-fusion">&#x25C0; previous fusion</button> ' +
      '<button id="next-fusion">next fusion &#x25B6;</button></span></p>';
    box.innerHTML = html;
    const hits = M.exact ? hitsOf(c) : null;
    for (let ri = 0; ri < RULES.length; ri++) {
      const rule = RULES[ri];
      const sec = document.createElement("div");
      sec.className = "rule-panel"; sec.dataset.rule = rule;
      const cur = state.views[ri].cur;
      let h = "<h4>" + (RULE_NAMES[rule] || rule) + ": now m_E " + fmt(cur.e[c] / Q) + ", m_O " + fmt(cur.o[c] / Q) +
        ", m_U " + fmt(cur.u[c] / Q) + ", BetP(O) " + fmt((cur.o[c] + 0.5 * cur.u[c]) / Q) + " \u2192 <b>" + DEC_NAME[cur.dec[c]] + "</b></h4>";
      sec.innerHTML = h;
      sec.append(historyCanvas(ri, c));
      const legend = document.createElement("div"); legend.className = "note";
      legend.innerHTML = '<span style="color:rgb(20,110,160)">&#x2501; m_E</span> <span style="color:rgb(170,20,30)">&#x2501; m_O</span> ' +
        '<span style="color:rgb(120,120,120)">&#x2501; m_U</span> over the run (click the plot to jump); dashed: this step.';
      sec.append(legend);
      const t = document.createElement("div");
      if (M.kind === "laser_log") {
        t.innerHTML = laserCellHtml(row, col, ri, rule);
      } else if (!M.exact) {
        t.innerHTML = M.laser
          ? '<p class="note">This run fused a laser\'s scans, whose fusions this panel does not recompute: the masses above are ' +
            "quantised to 1e-4.</p>"
          : M.forgets
          ? '<p class="note">This run\'s grid forgets as time passes (grid.forget), which this panel does not recompute: ' +
            "the masses above are quantised to 1e-4.</p>"
          : '<p class="note">The exact per-reading data did not fit this file\'s size budget: the masses above are ' +
            "quantised to 1e-4. Make a replay of a shorter run (or a coarser grid) to see the fusion arithmetic.</p>";
      } else {
        const X = exactCell(row, col, ri, k, hits);
        let s = '<p class="note">Fusion at step ' + k + " under " + (RULE_NAMES[rule] || rule) + " (a = the cell's masses so far, b = the reading's):</p>" +
          '<div class="formula">' + FORMULA[rule] + "</div>" +
          '<table class="fusion"><tr><th class="txt"></th><th>m_E</th><th>m_O</th><th>m_U</th></tr>' +
          '<tr><td class="txt">before this step (a)</td>' + triple(X.before, "r" + ri + "-before") + "</tr></table>";
        if (X.steps.length === 0) {
          s += '<p class="note" data-key="r' + ri + '-none">No reading of this step changed this cell' +
            (X.lastK >= 0 ? " (its last fusion was at step " + X.lastK + ")." : " (no reading has reached it yet).") + "</p>";
        } else {
          s += '<table class="fusion"><tr><th colspan="5"></th><th colspan="3">the reading&rsquo;s masses b</th><th>conflict</th><th colspan="3">result</th></tr><tr><th>sonar</th><th>range (m)</th><th>d (m)</th><th>angle (\u00b0)</th><th class="txt">zone of the inverse model</th>' +
            "<th>b_E</th><th>b_O</th><th>b_U</th><th>K</th><th>m_E</th><th>m_O</th><th>m_U</th></tr>";
          X.steps.forEach((st, n) => {
            const key = "r" + ri + "-s" + n;
            s += '<tr data-sonar="' + st.j + '"><td>' + st.j + "</td><td>" + (st.sm.noEcho ? "no echo" : st.r.toFixed(4)) + "</td><td>" +
              st.sm.d.toFixed(4) + "</td><td>" + (st.sm.ang * 180 / Math.PI).toFixed(2) + '</td><td class="txt">' + st.sm.zone + "</td>" +
              triple([st.sm.me, st.sm.mo, st.sm.mu], key + "-b") + numCell(st.K, key + "-k") + triple(st.after, key + "-after") + "</tr>";
          });
          s += "</table>";
        }
        s += '<table class="fusion"><tr><td class="txt">after this step</td>' + triple(X.after, "r" + ri + "-after") + "</tr></table>";
        s += '<p class="note">\u03b5 = ' + MD.eps + " m, \u03ba = " + MD.kappa[rule] + (MD.angw ? ", angular weighting on" : "") +
          "; readings in the sonars' order, each fused into the result of the one before. " +
          "d and the angle are those of the cell's centre from the sonar and off the beam's axis: a cell counts when " +
          "any part of it lies in the beam, so its centre can be outside.</p>";
        t.innerHTML = s;
      }
      sec.append(t);
      box.append(sec);
    }
    document.getElementById("prev-fusion").onclick = () => jumpFusion(c, -1);
    document.getElementById("next-fusion").onclick = () => jumpFusion(c, +1);
  }

  // The cell panel of a laser log: the beams that touched the cell since the previous key frame
  // and each fusion, recomputed from the log's beams (or why not).
  function laserCellHtml(row, col, ri, rule) {
    if (!M.laser_exact) {
      return '<p class="note">The log\'s beams did not fit this file\'s size budget: the masses above are quantised to 1/' + Q +
        ". Make a replay with a larger --html-budget-mb (or a coarser grid) to see the fusion arithmetic.</p>";
    }
    const k = D.frames[state.f], kFrom = state.f > 0 ? D.frames[state.f - 1] : -1;
    const X = exactLaserCell(row, col, kFrom, k), LM = M.laser_model, MAXROWS = 200;
    let s = '<p class="note">Scans ' + (kFrom + 1) + "\u2013" + k + " (since the previous key frame) under " + (RULE_NAMES[rule] || rule) +
      ": every beam whose ray crosses this cell, in order (a = the cell's masses so far, b = the beam's):</p>" +
      '<div class="formula">' + FORMULA[rule] + "</div>" +
      '<table class="fusion"><tr><th class="txt"></th><th>m_E</th><th>m_O</th><th>m_U</th></tr>' +
      '<tr><td class="txt">before these scans (a)</td>' + triple(X.before, "r" + ri + "-before") + "</tr></table>";
    if (X.steps.length === 0) {
      s += '<p class="note" data-key="r' + ri + '-none">No beam of these scans crossed this cell' +
        (X.lastK >= 0 ? " (the last one that did was in scan " + X.lastK + ")." : " (no beam has reached it yet).") + "</p>";
    } else {
      s += '<table class="fusion"><tr><th colspan="5"></th><th colspan="3">the beam&rsquo;s masses b</th><th>conflict</th><th colspan="3">result</th></tr>' +
        '<tr><th>scan</th><th>beam</th><th>range (m)</th><th>in cell (m along the ray)</th><th class="txt">zone of the laser model</th>' +
        "<th>b_E</th><th>b_O</th><th>b_U</th><th>K</th><th>m_E</th><th>m_O</th><th>m_U</th></tr>";
      X.steps.slice(0, MAXROWS).forEach((st, n) => {
        const key = "r" + ri + "-s" + n;
        s += '<tr data-scan="' + st.k + '" data-beam="' + st.b + '"><td>' + st.k + "</td><td>" + st.b + "</td><td>" +
          (st.p.noEcho ? "no return" : st.r.toFixed(3)) + "</td><td>" + st.p.t0.toFixed(3) + "\u2013" + st.p.t1.toFixed(3) +
          '</td><td class="txt">' + st.p.zone + "</td>" + triple([st.p.be, st.p.bo, 1.0 - st.p.be - st.p.bo], key + "-b") +
          numCell(st.K, key + "-k") + triple(st.after, key + "-after") + "</tr>";
      });
      s += "</table>";
      if (X.steps.length > MAXROWS) s += '<p class="note">' + (X.steps.length - MAXROWS) + " more fusions of these scans not listed.</p>";
    }
    s += '<table class="fusion"><tr><td class="txt">after scan ' + k + '</td>' + triple(X.after, "r" + ri + "-after") + "</tr></table>";
    s += '<p class="note" data-key="r' + ri + '-count" data-val="' + X.n + '">' + X.n + " fusions of this cell from the first scan to this one. " +
      "A beam is its ray: a cell it crosses wholly before r \u2212 \u03b5 gets b_E = " + LM.free + ", one within \u03b5 = " + LM.eps +
      " m of the return b_O = " + LM.occ + ", a beam with no return b_E = " + LM.free_ne + " (robosim.evidence.laser_model).</p>";
    return s;
  }

  // The previous or next frame at which the selected cell changes under the first rule.
  function jumpFusion(c, dir) {
    const R = D.rules[0], F = M.n_frames;
    for (let g = state.f + dir; g >= 0 && g < F; g += dir) {
      for (let x = R.off[g]; x < R.off[g + 1]; x++) if (R.cell[x] === c) { go(g); return; }
    }
  }

  function select(row, col) { state.sel = [row, col]; redraw(); }

  // --- timeline ----------------------------------------------------------------------------------
  function redraw() {
    for (const v of state.views) drawView(v);
    const k = D.frames[state.f];
    document.getElementById("slider").value = state.f;
    const cm = document.getElementById("cost-max");
    if (cm && state.layer === "cost") cm.textContent = (state.costMax || 0).toFixed(1);
    document.getElementById("stepinfo").textContent = "step " + k + " of " + (M.n_readings - 1) +
      "   t = " + (k * M.dt_s).toFixed(1) + " s" + (M.every > 1 ? "   (every " + M.every + "th step kept)" : "");
    renderCell();
    document.body.dataset.frame = String(state.f);
  }
  function go(f) { state.f = Math.max(0, Math.min(M.n_frames - 1, f)); redraw(); }
  let timer = null;
  function play(on) {
    state.playing = on;
    document.getElementById("play").innerHTML = on ? "&#x23F8;&#xFE0E; pause" : "&#x25B6;&#xFE0E; play";
    if (timer) { clearTimeout(timer); timer = null; }
    if (on) tick();
  }
  function tick() {
    const speed = parseFloat(document.getElementById("speed").value);
    if (state.f >= M.n_frames - 1) { play(false); return; }
    go(state.f + 1);
    timer = setTimeout(tick, Math.max(10, (1000 * M.dt_s * M.every) / speed));
  }

  function setLayer(name) {
    state.layer = name; document.getElementById("layer").value = name;
    document.getElementById("legend").innerHTML = LEGENDS[name]();
    redraw();
  }

  async function main() {
    await load();
    const title = M.world;
    document.getElementById("title").textContent = title;
    document.getElementById("summary").textContent = "rule" + (RULES.length > 1 ? "s " : " ") +
      RULES.map((r) => RULE_NAMES[r] || r).join(" and ") + " \u00b7 controller " + M.controller + " \u00b7 seed " + M.seed +
      " \u00b7 " + M.outcome + " after " + M.sim_time_s.toFixed(1) + " s, " + M.path_length_m.toFixed(1) + " m \u00b7 cells " +
      CS + " m (" + NX + " \u00d7 " + NY + ") \u00b7 " + M.n_readings + " ring readings of " + S + " sonars" +
      (M.laser ? " and a laser of " + M.laser.angles.length + " beams" : "");
    document.getElementById("footer").textContent = "Made by robosim from a trace of the run; the layers show masses " +
      "rounded to 1e-4, the cell panel recomputes them exactly from the recorded readings. Planner cost-to-go: " + M.planner_cost + ".";
    document.getElementById("footer").dataset.cost = D.cost ? "1" : "0";
    if (M.kind === "laser_log") {
      document.getElementById("summary").textContent = "a recorded laser log mapped by " + (RULE_NAMES[RULES[0]] || RULES[0]) +
        " \u00b7 " + M.n_readings + " scans of a laser of " + M.laser.angles.length + " beams over " + M.sim_time_s.toFixed(0) + " s, " +
        M.path_length_m.toFixed(1) + " m driven \u00b7 cells " + CS + " m (" + NX + " \u00d7 " + NY + ") \u00b7 " + M.n_frames +
        " key frames, one every " + M.scans_per_frame + " scans";
      document.getElementById("footer").textContent = "Made by robosim map from the log; the layers show masses rounded to 1/" + Q +
        " at each key frame (the map between key frames is not drawn), the scan drawn is the key frame's, and " +
        (M.laser_exact ? "the cell panel recomputes a cell's fusions from every beam of the log." : "the log's beams did not fit: the cell panel shows the rounded masses.") +
        " Truth: the log's yardstick (docs/real.md).";
      for (const id of ["show-beams", "show-walls"]) document.getElementById(id).parentElement.hidden = true;  // no sonars, no walls
      const opt = document.querySelector('#layer option[value="conflict"]');
      if (opt) opt.remove();  // the map does not keep each cell's last conflict
      document.getElementById("layer").querySelector('option[value="truth"]').textContent = "the log's yardstick";
    }
    const avail = Math.max(320, Math.min(1400, window.innerWidth - 600));
    const width = Math.round(Math.min(640, (avail - 10 * (RULES.length - 1)) / RULES.length));
    for (let i = 0; i < RULES.length; i++) state.views.push(makeView(i, width));
    const slider = document.getElementById("slider");
    slider.max = String(M.n_frames - 1);
    slider.addEventListener("input", () => go(parseInt(slider.value, 10)));
    document.getElementById("first").onclick = () => go(0);
    document.getElementById("back").onclick = () => { play(false); go(state.f - 1); };
    document.getElementById("fwd").onclick = () => { play(false); go(state.f + 1); };
    document.getElementById("play").onclick = () => play(!state.playing);
    document.getElementById("layer").onchange = (e) => setLayer(e.target.value);
    for (const id of ["show-beams", "show-scan", "show-noecho", "show-path", "show-walls"]) document.getElementById(id).onchange = redraw;
    if (D.cost) {
      const o = document.createElement("option"); o.value = "cost"; o.textContent = "the planner's cost-to-go";
      document.getElementById("layer").append(o);
    }
    const more = [];
    if (M.adaptive) more.push(["keo", "K_EO: something arrived (remembered conflict)"],
      ["koe", "K_OE: something left (remembered conflict)"], ["moving", "labels with \u201cmoving\u201d"]);
    if (D.mv) more.push(["movers", "the movers' cells (truth)"]);
    for (const [value, text] of more) {
      const o = document.createElement("option"); o.value = value; o.textContent = text;
      document.getElementById("layer").append(o);
    }
    const layers = Array.from(document.getElementById("layer").options).map((o) => o.value);
    document.addEventListener("keydown", (e) => {
      if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
      if (e.key === " ") { e.preventDefault(); play(!state.playing); }
      else if (e.key === "ArrowRight") { play(false); go(state.f + 1); }
      else if (e.key === "ArrowLeft") { play(false); go(state.f - 1); }
      else if (e.key === "Home") go(0);
      else if (e.key === "End") go(M.n_frames - 1);
      else if (e.key >= "1" && e.key <= "9" && layers[+e.key - 1]) setLayer(layers[+e.key - 1]);
    });
    setLayer("belief");
    // For tests and for a lecturer's console: go to a step, select a cell, read the state.
    window.__replay = {
      meta: M, goFrame: go, select: select, setLayer: setLayer,
      frameOfStep: (k) => { let g = 0; while (g < M.n_frames - 1 && D.frames[g] < k) g++; return g; },
      // The current frame's layer values of a cell under rule ri (quantised, as drawn).
      cellLayers: (ri, row, col) => { const cur = state.views[ri].cur, c = row * NX + col;
        return { keo: cur.keo[c] / AQ, koe: cur.koe[c] / AQ, moving: cur.mov[c], mover: cur.mv[c], dec: cur.dec[c] }; },
      exactCell: (row, col, ri, k) => exactCell(row, col, ri, k, hitsOf(row * NX + col)),
      exactLaserCell: exactLaserCell, frameScan: (g) => D.frames[g],
      ready: true,
    };
    document.body.dataset.ready = "1";
  }
  main().catch((e) => showError(e && e.stack ? e.stack : e));
})();
