"""What a person looks at: the figures (:mod:`.bag_plot`, :mod:`.figures`, one look in
:mod:`.style`), the 3-D scene (:mod:`.scene`), the live Foxglove view (:mod:`.view`,
:mod:`.live`, :mod:`.foxglove_layout`), the web page of a bag (:mod:`.web`), an offline run
as a bag to open in a viewer (:mod:`.trajectory_bag`) and progress lines
(:mod:`.progress`)."""
from tether_hil.present.bag_plot import plot_bag
from tether_hil.present.figures import plot_compare, plot_dispersions, plot_histograms, plot_roa
from tether_hil.present.live import LiveView
from tether_hil.present.trajectory_bag import write_trajectory
from tether_hil.present.view import ViewConfig
from tether_hil.present.web import ViewServer

__all__ = ['LiveView', 'ViewConfig', 'ViewServer', 'plot_bag', 'plot_compare',
           'plot_dispersions', 'plot_histograms', 'plot_roa', 'write_trajectory']
