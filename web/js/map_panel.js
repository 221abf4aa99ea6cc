// The map controls' building blocks: a Leaflet control built by a function, whose clicks and
// wheel stay in it, and a button that opens a panel laid over the map beside its control
// (above it in a bottom corner, below in a top one), so that the control keeps its size.

// A Leaflet control at `position` whose content `build(div)` makes.
export function control(position, build, className = '') {
  const Ctl = L.Control.extend({
    onAdd() {
      const div = L.DomUtil.create('div', `leaflet-control auslun-ctl ${className}`.trim());
      L.DomEvent.disableClickPropagation(div);
      L.DomEvent.disableScrollPropagation(div);
      build(div);
      return div;
    },
  });
  return new Ctl({ position });
}

// A control's button opening a panel over the map (above it in a bottom corner, below in a top one).
export function panelToggle(button, panel) {
  button.setAttribute('aria-expanded', 'false');
  button.addEventListener('click', () => {
    panel.hidden = !panel.hidden;
    button.setAttribute('aria-expanded', String(!panel.hidden));
    button.classList.toggle('active', !panel.hidden);
  });
}
