set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-energy-e5f75af63d6b.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case e5f75af63d6b: energies'
plot 'check-dam-spacing-energy-e5f75af63d6b.dat' using 1:2 with lines title 'E_K', 'check-dam-spacing-energy-e5f75af63d6b.dat' using 1:3 with lines title 'E_P', 'check-dam-spacing-energy-e5f75af63d6b.dat' using 1:4 with lines title 'E_D'
set output 'check-dam-spacing-flow-e5f75af63d6b.png'
set ylabel 'flow rate (m3/s)'
set title 'case e5f75af63d6b: flow rate at each plane'
plot 'check-dam-spacing-flow-e5f75af63d6b.dat' index 0 using 1:2 with lines title 'p1', 'check-dam-spacing-flow-e5f75af63d6b.dat' index 1 using 1:2 with lines title 'p2'
