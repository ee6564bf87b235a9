// The dashboard page: one WebSocket of JSON frames (see docs/dashboard.md); no library.
// Text from a frame goes into the page through textContent only, never as markup.
'use strict';
(function () {
  const METHODS = ['rula', 'reba', 'dula', 'deba'];
  const CHART_COLORS = {rula: '#ff6b6b', dula: '#ffb36b', reba: '#6bb8ff', deba: '#c08bff'};
  const CHART_MAX = {rula: 7, dula: 7, reba: 15, deba: 15};
  const WINDOW_MS = 60000;
  const SVG = 'http://www.w3.org/2000/svg';
  const history = [];  // [time ms, {method: score}]
  // What was shown and when: [stamp_ns, Date.now() ms, server's sent_ms] (read by the tests
  // and the benchmark).
  window.dashboardShown = [];
  window.dashboardFrames = 0;
  const $ = (id) => document.getElementById(id);

  function setText(id, text) {
    const element = $(id);
    if (element.textContent !== text) element.textContent = text;
  }

  function showScores(frame) {
    for (const method of METHODS) {
      const entry = frame.scores[method];
      const card = $('card-' + method);
      if (!entry) {
        continue;
      }
      setText('score-' + method, String(entry.score));
      setText('level-' + method, entry.band_text + ' (' + (method === 'rula' ||
        method === 'dula' ? 'action level ' : 'risk level ') + entry.band + ')');
      card.className = 'card risk-' + entry.risk;
      card.dataset.stamp = String(frame.stamp_ns);
      card.dataset.band = String(entry.band);
    }
    const error = $('input-error');
    error.hidden = !frame.error;
    if (frame.error) error.textContent = 'input rejected: ' + frame.error;
    if (frame.stamp_ns !== null) {
      setText('stamp', 'joint state ' + (frame.stamp_ns / 1e9).toFixed(3) + ' s');
    }
  }

  function drawChart(now) {
    const canvas = $('chart');
    const ctx = canvas.getContext('2d');
    const w = canvas.width, h = canvas.height;
    ctx.clearRect(0, 0, w, h);
    ctx.strokeStyle = '#2a3038';
    ctx.lineWidth = 1;
    for (let i = 0; i <= 6; i++) {
      const x = w * i / 6;
      ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, h); ctx.stroke();
    }
    ctx.fillStyle = '#8a94a3';
    ctx.font = '11px sans-serif';
    ctx.fillText('-60 s', 4, h - 4);
    ctx.fillText('now', w - 26, h - 4);
    ctx.fillText('share of the top score', 4, 12);
    for (const method of METHODS) {
      ctx.strokeStyle = CHART_COLORS[method];
      ctx.lineWidth = 2;
      ctx.beginPath();
      let started = false;
      for (const [t, scores] of history) {
        const value = scores[method];
        if (value === undefined) continue;
        const x = w - (now - t) / WINDOW_MS * w;
        const y = h - 16 - (value / CHART_MAX[method]) * (h - 32);
        if (started) ctx.lineTo(x, y); else { ctx.moveTo(x, y); started = true; }
      }
      ctx.stroke();
    }
  }

  function drawFigure(svg, figure, ghost, view) {
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    // Front: seen from ahead (+x), the body's left (+y) on the right. Side: seen from its
    // right, facing right (+x to the right). Screen y is -z (z up).
    const project = view === 'front' ? (p) => [p[1], -p[2]] : (p) => [p[0], -p[2]];
    const floor = document.createElementNS(SVG, 'line');
    for (const [k, v] of [['x1', -0.9], ['x2', 0.9], ['y1', 0], ['y2', 0],
      ['stroke', '#444'], ['stroke-width', 0.01]]) floor.setAttribute(k, v);
    svg.appendChild(floor);
    for (const [data, width, cls] of [[ghost, 0.05, 'ghost'], [figure, 0.04, 'body']]) {
      if (!data) continue;
      for (const s of data.segments) {
        const a = project(s.slice(0, 3)), b = project(s.slice(3, 6));
        const line = document.createElementNS(SVG, 'line');
        line.setAttribute('x1', a[0]); line.setAttribute('y1', a[1]);
        line.setAttribute('x2', b[0]); line.setAttribute('y2', b[1]);
        line.setAttribute('stroke', s[6]);
        line.setAttribute('stroke-opacity', s[7]);
        line.setAttribute('stroke-width', width);
        line.setAttribute('stroke-linecap', 'round');
        line.setAttribute('class', cls);
        svg.appendChild(line);
      }
    }
  }

  function showBody(frame) {
    const key = JSON.stringify([frame.skeleton && frame.skeleton.stamp_ns,
      frame.ghost && frame.ghost.stamp_ns, frame.skeleton && frame.skeleton.segments.length]);
    if (key === showBody.last) return;
    showBody.last = key;
    drawFigure($('view-front'), frame.skeleton, frame.ghost, 'front');
    drawFigure($('view-side'), frame.skeleton, frame.ghost, 'side');
    setText('skeleton-text', frame.skeleton ? frame.skeleton.text : '');
  }

  function pretty(joint) {
    return joint.replace(/_/g, ' ');
  }

  function showTopJoints(frame) {
    const list = $('top-joints');
    const top = frame.top_joints;
    if (!top) return;
    setText('top-method', 'by ' + top.method.toUpperCase() + "'s gradient");
    const items = top.joints.map((j) => {
      const li = document.createElement('li');
      const dir = document.createElement('span');
      dir.className = 'dir';
      dir.textContent = (j.direction === 'decrease' ? '\u2193 decrease ' : '\u2191 increase ');
      li.appendChild(dir);
      li.appendChild(document.createTextNode(pretty(j.joint) + ' (now ' + j.angle_deg +
        '\u00b0, ' + Math.abs(j.gradient).toFixed(2) + ' per rad)'));
      li.dataset.joint = j.joint;
      li.dataset.direction = j.direction;
      return li;
    });
    if (!items.length) {
      const li = document.createElement('li');
      li.className = 'empty';
      li.textContent = 'none: the gradient is zero here (no small change lowers the score)';
      items.push(li);
    }
    list.replaceChildren(...items);
  }

  function showSuggested(frame) {
    const s = frame.suggested;
    if (!s) return;
    const key = JSON.stringify(s);
    if (key === showSuggested.last) return;
    showSuggested.last = key;
    const rows = [];
    const head = document.createElement('tr');
    for (const title of ['joint', 'now', 'suggested', 'change']) {
      const th = document.createElement('th');
      th.textContent = title;
      head.appendChild(th);
    }
    rows.push(head);
    for (const j of s.joints) {
      const tr = document.createElement('tr');
      const fmt = (v) => (v === null ? '-' : v.toFixed(1) + '\u00b0');
      for (const text of [pretty(j.joint), fmt(j.now_deg), fmt(j.suggested_deg),
        fmt(j.change_deg)]) {
        const td = document.createElement('td');
        td.textContent = text;
        tr.appendChild(td);
      }
      rows.push(tr);
    }
    $('suggested').tBodies[0].replaceChildren(...rows);
  }

  function showTeleop(frame) {
    const t = frame.teleop;
    if (!t) return;
    setText('teleop-phase', (t.task ? t.task + ': ' : '') + t.phase);
    $('teleop-progress').value = t.progress || 0;
    setText('teleop-progress-text', ((t.progress || 0) * 100).toFixed(0) + ' %');
    setText('teleop-error', t.task_error_m === undefined ? '-' :
      (t.task_error_m * 1000).toFixed(1) + ' mm');
    setText('teleop-clutches', String(t.clutches));
    setText('teleop-suggestions', String(t.suggestions));
  }

  function onFrame(frame) {
    const now = Date.now();
    showScores(frame);
    showTopJoints(frame);
    showSuggested(frame);
    showTeleop(frame);
    showBody(frame);
    if (frame.stamp_ns !== null && frame.stamp_ns !== onFrame.lastStamp) {
      onFrame.lastStamp = frame.stamp_ns;
      const scores = {};
      for (const m of METHODS) {
        if (frame.scores[m]) scores[m] = parseFloat(frame.scores[m].score);
      }
      history.push([now, scores]);
      while (history.length && now - history[0][0] > WINDOW_MS) history.shift();
      window.dashboardShown.push([frame.stamp_ns, Date.now(), frame.sent_ms]);
      if (window.dashboardShown.length > 20000) window.dashboardShown.splice(0, 10000);
    }
    window.dashboardFrames += 1;
    drawChart(now);
  }

  function connect() {
    const token = new URLSearchParams(location.search).get('token') || '';
    const scheme = location.protocol === 'https:' ? 'wss://' : 'ws://';
    const url = scheme + location.host + '/ws' + (token ? '?token=' +
      encodeURIComponent(token) : '');
    const socket = new WebSocket(url);
    const state = $('connection');
    socket.onopen = () => { state.dataset.state = 'open'; state.textContent = 'live'; };
    socket.onmessage = (event) => {
      try {
        onFrame(JSON.parse(event.data));
      } catch (error) {
        console.error('bad frame', error);
      }
    };
    socket.onclose = () => {
      state.dataset.state = 'closed';
      state.textContent = 'disconnected, retrying';
      setTimeout(connect, 1000);
    };
  }

  connect();
})();
